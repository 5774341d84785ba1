"""Features in the task frame (the paper's Sec. III-B, and :mod:`skillprior.features.object`).

For a skill that starts at time step ``s``: every task part of every object (the whole object,
then its affordance parts) is taken at the object's pose at ``s``; its points are mapped to
``base_link`` and an axis-aligned box is fitted. The *task frame* has ``base_link``'s axes and
its origin at the hand's position at ``s`` (the skill's initial hand position). Per part::

    pos(o, part, a) = box centre along a − hand position at s along a
    size(o, part, a) = box extent along a                                   (a ∈ x, y, z)

The demonstrator computes them from the object's recorded point-cloud model and its ground-truth
catalogue labels (``ObjectTrack.points`` / ``gt_part`` / ``part_names`` in the dataset) mapped to
the task parts by :meth:`~skillprior.sim.tasks.task.Task.affordance_labels`, so anyone can
recompute them from the file. Per slot, M grows by 6 · (1 + number of affordance parts). A
skill's *demonstrated goal* per component is ``hand_pos[e] − hand_pos[s]`` with ``(s, e)`` the
skill's segment.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from skillprior.data.affordance import LabelledCloud
from skillprior.geometry import part_box, transform_points
from skillprior.names import AXES, WHOLE

if TYPE_CHECKING:
    from skillprior.sim.tasks.task import Task

FeatureKey = tuple[str, str, str, str]
"""A part feature's key: (object slot, part, kind, axis)."""


class PartFeatures:
    """Part boxes of all objects at one instant, in the task frame with origin ``origin``.

    ``boxes[slot][part] = (centre (3,), extent (3,))`` in base_link (absolute); features are
    read through :meth:`value` / :meth:`pos` / :meth:`len` (relative to ``origin``). From
    :meth:`from_clouds` the parts are :data:`WHOLE`, every catalogue part of the cloud's labels
    and, given a task, the task's affordance parts (the rules read these; way points may also
    use catalogue parts).
    """

    def __init__(self, boxes: Mapping[str, Mapping[str, tuple[np.ndarray, np.ndarray]]],
                 origin: np.ndarray) -> None:
        self.boxes = boxes
        self.origin = np.asarray(origin, dtype=np.float64)

    @classmethod
    def from_clouds(cls, parts: Mapping[str, LabelledCloud], poses: Mapping[str, np.ndarray],
                    origin: np.ndarray, task: Task | None = None) -> PartFeatures:
        """Boxes of each part's cloud points at ``poses`` (slot → (4, 4)); see module docs.

        ``parts[slot]`` carries catalogue labels. The boxes are :data:`WHOLE` (all points), each
        catalogue part, and with ``task`` each of the slot's affordance parts
        (:meth:`Task.affordance_labels`), which the task's rules refer to.
        """

        def box(pts: np.ndarray, slot: str, name: str) -> tuple[np.ndarray, np.ndarray]:
            if len(pts) == 0:
                raise ValueError(f"{slot}: part {name!r} has no points in the cloud model")
            return part_box(pts)

        boxes: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
        for slot, op in parts.items():
            world = transform_points(poses[slot], op.points)
            boxes[slot] = {WHOLE: box(world, slot, WHOLE)}
            for i, name in enumerate(op.part_names):
                boxes[slot][name] = box(world[op.labels == i], slot, name)
            if task is not None:
                labels = task.affordance_labels(slot, op.part_names, op.labels)
                for i, name in enumerate(task.task_part_names[slot][1:]):
                    boxes[slot][name] = box(world[labels == i], slot, name)
        return cls(boxes, origin)

    def _box(self, obj: str, part: str) -> tuple[np.ndarray, np.ndarray]:
        try:
            return self.boxes[obj][part]
        except KeyError:
            known = {k: sorted(v) for k, v in self.boxes.items()}
            raise KeyError(f"no part {obj}.{part}; known: {known}") from None

    def pos(self, obj: str, part: str) -> np.ndarray:
        """(3,) box centre relative to the origin (the task-frame position feature)."""
        return self._box(obj, part)[0] - self.origin

    def abs_pos(self, obj: str, part: str) -> np.ndarray:
        """(3,) box centre in base_link."""
        return self._box(obj, part)[0].copy()

    def len(self, obj: str, part: str) -> np.ndarray:
        """(3,) box extent."""
        return self._box(obj, part)[1].copy()

    def value(self, key: FeatureKey) -> float:
        obj, part, kind, axis = key
        a = AXES.index(axis)
        return float(self.pos(obj, part)[a] if kind == "pos" else self.len(obj, part)[a])

    def low(self, obj: str, part: str) -> np.ndarray:
        """(3,) the box's low corner in base_link."""
        c, e = self._box(obj, part)
        return c - e / 2

    def high(self, obj: str, part: str) -> np.ndarray:
        """(3,) the box's high corner in base_link."""
        c, e = self._box(obj, part)
        return c + e / 2

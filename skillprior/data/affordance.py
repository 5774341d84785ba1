"""A task file's ground-truth affordance parts, for every reader of the file.

A task file's objects carry catalogue part labels per point (``ObjectTrack.gt_part`` into
``ObjectTrack.part_names``). Which of them unite into each object's affordance parts (the cup's
bottom, the bowl's opening region, ...) is the file's own ``affordance_parts`` attribute (the
simulator's generator writes it; so can a real robot's recorder). A file without it counts every
catalogue part as one affordance part.

Both the part evaluation (:mod:`skillprior.perception.evaluate`) and the experiments' oracle
parts (:mod:`skillprior.learn.task_skills`) read the ground truth through here, so they agree.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from skillprior.data.demonstration import TaskData
from skillprior.names import WHOLE

__all__ = ["LabelledCloud", "affordance_definition", "affordance_labels", "gt_part_names",
           "track_affordance_labels"]


def affordance_definition(data: TaskData) -> dict[str, dict[str, tuple[str, ...]]]:
    """slot → ordered {affordance part: catalogue labels} for the file's objects (see module)."""
    stored = data.attrs.get("affordance_parts") if isinstance(data.attrs, Mapping) else None
    keys = sorted(data.demos[0].objects, key=lambda k: int(k[1:]))
    if stored is not None:
        if not isinstance(stored, Mapping):
            raise ValueError(f"task {data.task!r}: attribute affordance_parts must map slot → "
                             f"{{part: [labels]}}, got {type(stored).__name__}")
        return {k: {str(n): tuple(v) for n, v in dict(stored.get(k, {})).items()} for k in keys}
    return {k: {n: (n,) for n in data.demos[0].objects[k].part_names} for k in keys}


def gt_part_names(data: TaskData) -> list[tuple[str, ...]]:
    """Per object o1, o2, … its ground-truth feature parts: ``("whole", *affordance names)``."""
    return [(WHOLE, *parts) for parts in affordance_definition(data).values()]


def track_affordance_labels(data: TaskData, slot: str, track,
                            definition: Mapping | None = None) -> np.ndarray:
    """(P,) the affordance-part index of each of ``track``'s points (−1: in none)."""
    definition = affordance_definition(data) if definition is None else definition
    return affordance_labels(definition[slot], track.part_names, np.asarray(track.gt_part),
                             where=f"task {data.task!r} {slot} ({track.name})")


def affordance_labels(parts: Mapping[str, Sequence[str]], catalogue_part_names: Sequence[str],
                      gt_part: np.ndarray, where: str = "affordance_labels") -> np.ndarray:
    """(P,) int64: for points with catalogue labels ``gt_part`` (P,) (indices into
    ``catalogue_part_names``, −1 = unknown), the index ``i`` of the part of ``parts`` (one
    slot's ordered {affordance part: catalogue labels it unites}) containing the point, −1 for
    points in none. ValueError (prefixed by ``where``) for a label the object lacks or labels
    outside [−1, len(catalogue_part_names))."""
    names = tuple(catalogue_part_names)
    gt = np.asarray(gt_part)
    if gt.ndim != 1 or (gt.size and not np.issubdtype(gt.dtype, np.integer)):
        raise ValueError(f"{where}: gt_part must be a 1-D integer array, got shape {gt.shape} "
                         f"and dtype {gt.dtype}")
    if gt.size and (gt.min() < -1 or gt.max() >= len(names)):
        raise ValueError(f"{where}: gt_part holds labels in [{gt.min()}, {gt.max()}], outside "
                         f"[-1, {len(names)}) for parts {names}")
    lut = np.full(len(names) + 1, -1, dtype=np.int64)  # lut[-1] stays -1 for unknown
    for i, (part, labels) in enumerate(parts.items()):
        for label in labels:
            if label not in names:
                raise ValueError(f"{where}: affordance part {part!r} unites catalogue part "
                                 f"{label!r}, which the object lacks (its parts: {names})")
            if lut[names.index(label)] >= 0:
                raise ValueError(f"{where}: catalogue part {label!r} is in two affordance parts")
            lut[names.index(label)] = i
    return lut[gt.astype(np.int64)]


@dataclass(frozen=True)
class LabelledCloud:
    """An object's point-cloud model (object frame) labelled with parts: a part index per point
    (catalogue parts, or a task's affordance parts after :meth:`Task.feature_parts`)."""

    points: np.ndarray  # (P, 3)
    labels: np.ndarray  # (P,) int, index into part_names
    part_names: tuple[str, ...]

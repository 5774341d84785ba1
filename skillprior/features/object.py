"""Object features: position and size of each object part in the task frame (paper Sec. III-B).

For one demo and one skill segment (time steps ``start`` … ``end`` of the demo, both inclusive):
every part of every object is taken at the object's pose at ``start``, its points are mapped to
``base_link``, and an axis-aligned bounding box is fitted in the task frame (``base_link``'s axes,
origin at the hand's position at ``start``: the skill's initial hand position). An object's parts
are, as in the paper (Sec. III-A), part 1 the whole object (all its points) and then its
labelled parts 2 … n_parts + 1 (affordance parts from the ground truth, or parts extracted from
the demonstrations; a point labelled −1 is in no labelled part but still in the whole). Each
part gives six features, in this order::

    pos_o{k}_p{i}_x, pos_o{k}_p{i}_y, pos_o{k}_p{i}_z   box centre − initial hand position
    len_o{k}_p{i}_x, len_o{k}_p{i}_y, len_o{k}_p{i}_z   box extents (max − min)

with ``k`` the 1-based object index (o1 is the held object) and ``i`` the 1-based part index
(``p1`` the whole object). Features are ordered object-major, then part, then the six above:
M = 6 · Σ_k (1 + n_parts_k).

Each feature's :class:`FeatureInfo` also carries the geometry its meta features need (see
:mod:`skillprior.features.meta`): the part position p_jf (box centre at ``start``), the same
material point carried by the object's motion to ``end`` (p'_jf = R_e R_sᵀ (p_jf − t_s) + t_e),
the feature direction d_jf (the unit axis) and d'_jf = R_e R_sᵀ d_jf, and the hand positions at
``start`` and ``end``.

Missing parts: a labelled part (label ``0 … n_parts − 1``) without any point in a demo raises a
``ValueError`` naming the object and part. There is no NaN policy: a NaN feature would poison the
normalisation across demos and the Gibbs sampler downstream. A part that is absent from a demo
means the part matching across the task's demos failed; fix the matching, or drop that part
from every demo of the task so that the feature set stays consistent.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from skillprior.features._checks import as_float_array, as_index, as_int_array, as_poses
from skillprior.geometry import part_box, quat_to_matrix
from skillprior.names import AXES, KINDS, feature_name

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class ObjectParts:
    """One object in one demo, with its parts (checked by :func:`object_features`, not here).

    pose: (T, 7) xyz + wxyz of the object frame in ``base_link`` at every time step.
    points: (P, 3) the object's points in its own frame (P ≥ 1: they are the whole object).
    part_labels: (P,) int, the labelled part of each point: ``-1`` = none (the point is only in
        the whole), else ``0 … n_parts − 1`` (from part extraction or the ground truth).
    n_parts: number of labelled parts of this object (the whole not counted); the same in every
        demo of a task (after matching). The object has 1 + n_parts feature parts.
    """

    pose: np.ndarray
    points: np.ndarray
    part_labels: np.ndarray
    n_parts: int

    @classmethod
    def ground_truth(cls, track, affordance_labels=None,
                     n_parts: int | None = None) -> ObjectParts:
        """From a demo's object record with ground-truth parts (duck-typed: ``pose``, ``points``,
        ``gt_part`` (P,), ``part_names``, as :class:`skillprior.data.ObjectTrack`).

        Without ``affordance_labels`` every catalogue part is a labelled part; with them (P,)
        (e.g. :meth:`skillprior.sim.tasks.task.Task.affordance_labels`), those labels and
        ``n_parts`` affordance parts are used instead."""
        if affordance_labels is None:
            return cls(track.pose, track.points, track.gt_part, len(track.part_names))
        if n_parts is None:
            raise ValueError("n_parts: needed with affordance_labels")
        return cls(track.pose, track.points, affordance_labels, n_parts)


@dataclass(frozen=True)
class FeatureInfo:
    """What one feature is, and the geometry of its part in this demo's segment (base_link, m).

    name: e.g. ``"pos_o2_p1_z"``; object / part: 1-based indices (part 1 = the whole object);
    kind: ``"pos"`` | ``"len"``;
    axis: ``"x"`` | ``"y"`` | ``"z"``. These five (:attr:`key`) are the same across a task's
    demos. The rest varies per demo:
    part_start: p_jf, the part's box centre at the segment start;
    part_end: p'_jf, that material point of the part at the segment end;
    direction_start: d_jf, the unit axis of the feature; direction_end: d'_jf = R_e R_sᵀ d_jf;
    hand_start / hand_end: p_h / p'_h, the hand position at the segment's start / end.
    """

    name: str
    object: int
    part: int
    kind: str
    axis: str
    part_start: Vec3
    part_end: Vec3
    direction_start: Vec3
    direction_end: Vec3
    hand_start: Vec3
    hand_end: Vec3

    @property
    def key(self) -> tuple[str, int, int, str, str]:
        """(name, object, part, kind, axis): the demo-independent identity of the feature."""
        return (self.name, self.object, self.part, self.kind, self.axis)

    @property
    def axis_index(self) -> int:
        return AXES.index(self.axis)

    @property
    def sign(self) -> float:
        """ϕ_7: +1 for a position feature, −1 for a size feature."""
        return 1.0 if self.kind == "pos" else -1.0


def check_segment(hand_positions, start, end) -> tuple[np.ndarray, int, int]:
    """hand_positions (T, 3) float64 and the segment ``0 ≤ start ≤ end ≤ T − 1``."""
    hand = as_float_array(hand_positions, "hand_positions", (None, 3))
    n_steps = hand.shape[0]
    if n_steps == 0:
        raise ValueError("hand_positions: has no time steps (shape (0, 3))")
    s, e = as_index(start, "start"), as_index(end, "end")
    if not 0 <= s < n_steps:
        raise ValueError(f"start: {s} is outside the demo's time steps 0 … {n_steps - 1}")
    if not 0 <= e < n_steps:
        raise ValueError(f"end: {e} is outside the demo's time steps 0 … {n_steps - 1}")
    if s > e:
        raise ValueError(f"start: {s} is after end {e}")
    return hand, s, e


def _check_object(obj, k: int, n_steps: int):
    """Validated (pose (T, 7), points (P, 3), labels (P,), n_parts) of ``objects[k]``."""
    where = f"objects[{k}] (o{k + 1})"
    for attr in ("pose", "points", "part_labels", "n_parts"):
        if not hasattr(obj, attr):
            raise ValueError(f"{where}: expected an ObjectParts, it has no {attr!r}")
    pose = as_poses(obj.pose, f"{where}.pose", n_steps)
    points = as_float_array(obj.points, f"{where}.points", (None, 3))
    if points.shape[0] == 0:
        raise ValueError(f"{where}.points: has no points (the whole object needs at least one)")
    labels = as_int_array(obj.part_labels, f"{where}.part_labels", (points.shape[0],))
    n_parts = as_index(obj.n_parts, f"{where}.n_parts")
    if n_parts < 0:
        raise ValueError(f"{where}.n_parts: must be ≥ 0, got {n_parts}")
    bad = (labels < -1) | (labels >= n_parts)
    if bad.any():
        raise ValueError(
            f"{where}.part_labels: label {int(labels[bad][0])} is not -1 (no part) or a part "
            f"0 … {n_parts - 1} (n_parts = {n_parts})"
        )
    counts = np.bincount(labels[labels >= 0], minlength=n_parts)
    empty = np.flatnonzero(counts == 0)
    if empty.size:
        names = ", ".join(f"p{i + 2} (label {i})" for i in empty)
        raise ValueError(
            f"{where}.part_labels: part(s) {names} of o{k + 1} have no points in this demo; "
            f"every part 0 … {n_parts - 1} needs at least one point (missing parts are an "
            "error, never a NaN feature: fix the part matching or drop the part in all demos)"
        )
    return pose, points, labels, n_parts


def _object_list(objects) -> list:
    """o1, o2, … from a sequence or from a mapping with exactly the keys "o1" … "oK"."""
    if isinstance(objects, Mapping):
        want = [f"o{k + 1}" for k in range(len(objects))]
        if sorted(objects, key=str) != sorted(want):
            raise ValueError(f"objects: mapping keys must be {want}, got {sorted(objects)}")
        objects = [objects[k] for k in want]
    elif isinstance(objects, (str, bytes)) or not isinstance(objects, Sequence):
        raise ValueError(f"objects: expected a sequence of ObjectParts, got {type(objects)}")
    if len(objects) == 0:
        raise ValueError("objects: is empty; expected o1 (the held object) and the others")
    return list(objects)


def _vec(v: np.ndarray) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def object_features(
    hand_positions,
    objects: Sequence[ObjectParts] | Mapping[str, ObjectParts],
    start: int,
    end: int,
) -> tuple[np.ndarray, list[FeatureInfo]]:
    """Part bounding-box features of one demo's skill segment.

    Args:
        hand_positions: (T, 3) hand positions in ``base_link``.
        objects: the objects o1, o2, … (o1 the held one), each an :class:`ObjectParts` with
            poses over the same T time steps; a sequence, or a mapping ``{"o1": …, "o2": …}``.
        start: the segment's first time step, ``0 ≤ start ≤ end``.
        end: the segment's last time step (inclusive), ``end < T``.

    Returns:
        values (M,) float64 in the task frame (m), and M :class:`FeatureInfo` in the same order
        (object-major, then part — the whole object first, then labels 0 … n_parts − 1 —, then
        pos x/y/z, len x/y/z); M = 6 · Σ_k (1 + n_parts_k).

    Raises:
        ValueError: naming the argument: wrong shapes, NaN/inf, non-unit quaternions, labels
            out of range, a part without points, a bad segment.
    """
    hand, s, e = check_segment(hand_positions, start, end)
    objects = _object_list(objects)
    checked = [_check_object(obj, k, hand.shape[0]) for k, obj in enumerate(objects)]

    p_h, p_h_end = hand[s], hand[e]
    values: list[np.ndarray] = []
    infos: list[FeatureInfo] = []
    eye = np.eye(3)
    for k, (pose, points, labels, n_parts) in enumerate(checked):
        r_s, t_s = quat_to_matrix(pose[s, 3:], normalise=False), pose[s, :3]
        r_e, t_e = quat_to_matrix(pose[e, 3:], normalise=False), pose[e, :3]
        r_rel = r_e @ r_s.T  # the object's rotation over the segment, in base_link
        world = points @ r_s.T + t_s  # (P, 3) at the segment start
        for i in range(n_parts + 1):  # part 1: the whole object; part i + 1: label i − 1
            pts = world if i == 0 else world[labels == i - 1]
            centre, extent = part_box(pts)
            centre_end = r_rel @ (centre - t_s) + t_e
            values.append(np.concatenate([centre - p_h, extent]))
            for kind in KINDS:
                for a, axis in enumerate(AXES):
                    infos.append(
                        FeatureInfo(
                            name=feature_name(kind, k + 1, i + 1, axis),
                            object=k + 1,
                            part=i + 1,
                            kind=kind,
                            axis=axis,
                            part_start=_vec(centre),
                            part_end=_vec(centre_end),
                            direction_start=_vec(eye[a]),
                            direction_end=_vec(r_rel @ eye[a]),
                            hand_start=_vec(p_h),
                            hand_end=_vec(p_h_end),
                        )
                    )
    out = np.concatenate(values) if values else np.zeros(0)
    return out, infos

"""What executing a learned skill needs besides its weights: a plan, and the scene's features.

* :class:`SkillPlan` — a :class:`~skillprior.skill.Skill` with the duration it runs for and the
  hand's :class:`OrientationPath` (the skills learn only translation, like the paper; the
  orientation follows the demos' mean path over normalised time);
  :func:`plans_from_demos` builds them from a task file's demos.
* :func:`displace_goal` — a plan whose goal is moved by a fixed offset in the task frame
  (:data:`SABOTAGE_OFFSET` for the sabotaged control, whose reference is the task's rule skill,
  :func:`skillprior.sim.execute.controls.rule_skill`; :func:`sabotage_directions` for its
  sweep over the six axis directions).
* :func:`scene_features` — the object features (M,) of a scene at one instant, in the training
  order (:func:`skillprior.sim.execute.controls.feature_names_of`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from scipy.spatial.transform import Rotation, Slerp

from skillprior.data import TaskData
from skillprior.data.affordance import LabelledCloud
from skillprior.features import ObjectParts, object_features
from skillprior.geometry import part_box, poses_to_xyzwxyz, quat_to_matrix, transform_points
from skillprior.names import AXES, COMPONENTS, KINDS, feature_name, slot_index
from skillprior.skill import Skill

SABOTAGE_DISTANCE = 0.05
"""m: the sabotaged control's goal displacement (5 cm)."""
SABOTAGE_OFFSET = (SABOTAGE_DISTANCE, 0.0, 0.0)
"""m: the sabotaged control's goal displacement, 5 cm along the task frame's x."""
DIRECTIONS = ("+x", "-x", "+y", "-y", "+z", "-z")
"""The sweep's directions: the task frame's six axis directions (base_link's axes)."""


def sabotage_directions(distance: float = SABOTAGE_DISTANCE
                        ) -> dict[str, tuple[float, float, float]]:
    """The sabotaged control's direction sweep: :data:`DIRECTIONS` → the goal displacement (3,)
    m, ``distance`` along that axis direction of the task frame (``"+x"`` is
    :data:`SABOTAGE_OFFSET` for the default distance)."""
    distance = float(distance)
    if not (np.isfinite(distance) and distance > 0.0):
        raise ValueError(f"sabotage distance: expected a finite length > 0 (m), got {distance}")
    out = {}
    for d in DIRECTIONS:
        offset = [0.0, 0.0, 0.0]
        offset[COMPONENTS.index(d[1])] = distance if d[0] == "+" else -distance
        out[d] = tuple(offset)
    return out


class OrientationPath:
    """The hand's rotation relative to its start, over normalised time s ∈ [0, 1].

    ``rel(s) @ R_start`` is the hand's orientation (the rotation is in base_link, as the
    demonstrator turns the hand); s outside [0, 1] is clamped.
    """

    def __init__(self, s: np.ndarray, rel: Rotation) -> None:
        s = np.asarray(s, dtype=np.float64)
        if len(s) < 2:
            s, rel = np.array([0.0, 1.0]), Rotation.concatenate([rel[0], rel[0]])
        self._slerp = Slerp(s, rel)
        self.s = s

    @classmethod
    def constant(cls) -> OrientationPath:
        return cls(np.array([0.0, 1.0]), Rotation.identity(2))

    @classmethod
    def from_paths(cls, paths: Sequence[tuple[np.ndarray, np.ndarray]], n: int = 101
                   ) -> OrientationPath:
        """The mean path of several: each (times (T,), rotations (T, 3, 3)) → normalised time,
        relative to its first rotation, resampled on n points and averaged (chordal mean)."""
        grid = np.linspace(0.0, 1.0, n)
        rels = []
        for t, R in paths:
            t = np.asarray(t, dtype=np.float64)
            s = (t - t[0]) / max(t[-1] - t[0], 1e-12)
            rot = Rotation.from_matrix(np.asarray(R) @ np.asarray(R[0]).T)
            rels.append(Slerp(s, rot)(grid).as_quat())
        quats = np.stack(rels, axis=1)  # (n, demos, 4)
        mean = Rotation.concatenate([Rotation.from_quat(q).mean() for q in quats])
        return cls(grid, mean)

    def __call__(self, s: np.ndarray) -> np.ndarray:
        """(len(s), 3, 3) relative rotations."""
        return self._slerp(np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)).as_matrix()

    @property
    def total_angle_deg(self) -> float:
        return float(np.degrees(self._slerp([1.0]).magnitude()[0]))


@dataclass
class SkillPlan:
    """One skill to execute: the learned DMP, its duration (s) and orientation path."""

    skill: Skill
    duration: float
    orientation: OrientationPath = field(default_factory=OrientationPath.constant)


def plans_from_demos(data: TaskData, skills: Mapping[str, Skill],
                     durations: Mapping[str, float] | None = None) -> dict[str, SkillPlan]:
    """A :class:`SkillPlan` per skill of ``skills`` with the demos' mean duration and mean
    orientation path over the skill's segment."""
    out = {}
    for name, skill in skills.items():
        segs = [d.segments[name] for d in data.demos]
        paths = []
        for d, (s, e) in zip(data.demos, segs, strict=True):
            R = quat_to_matrix(d.hand_quat[s:e + 1])
            paths.append((d.time[s:e + 1], R))
        mean_dur = float(np.mean([d.time[e] - d.time[s] for d, (s, e) in
                                  zip(data.demos, segs, strict=True)]))
        dur = float(durations[name]) if durations and name in durations else mean_dur
        out[name] = SkillPlan(skill, dur, OrientationPath.from_paths(paths))
    return out


def displaced_skill(skill: Skill, offset: Sequence[float]) -> Skill:
    """``skill`` with its goal offset moved by ``offset`` (3,) m in the task frame (base_link's
    axes; the components x, y, z): the bias b_d0 (the goal offset's constant) plus offset_d.

    Every other weight is the same, so in any scene the displaced skill comes to rest exactly
    ``offset`` from where ``skill`` does (the DMP's goal is y0 + v_d0). The metadata records
    the displacement (``"goal_displacement"``, added to any earlier one).
    """
    offset = np.asarray(offset, dtype=np.float64)
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise ValueError(f"offset: expected 3 finite numbers (m), got {offset.tolist()}")
    if list(skill.components) != list(COMPONENTS):
        raise ValueError(f"displaced_skill: components {skill.components}, expected "
                         f"{list(COMPONENTS)}")
    bias = skill.bias.detach().clone()
    bias[:, 0] += torch.as_tensor(offset, dtype=bias.dtype)
    before = np.asarray(skill.metadata.get("goal_displacement", (0.0, 0.0, 0.0)), float)
    metadata = {**skill.metadata, "goal_displacement": (before + offset).tolist()}
    return Skill(list(skill.feature_names), list(skill.components),
                 skill.weights.detach().clone(), bias, skill.selected.detach().clone(),
                 constants=skill.constants, num_steps=skill.num_steps, metadata=metadata)


def displace_goal(plan: SkillPlan, offset: Sequence[float] = SABOTAGE_OFFSET) -> SkillPlan:
    """The plan with its skill's goal moved by ``offset`` (m, task frame; default
    :data:`SABOTAGE_OFFSET`): the same duration and orientation path
    (:func:`displaced_skill`)."""
    return SkillPlan(displaced_skill(plan.skill, offset), plan.duration, plan.orientation)


def scene_features(hand_pos: np.ndarray, parts: Mapping[str, LabelledCloud],
                   poses: Mapping[str, np.ndarray],
                   part_map: Mapping[str, Sequence[int | None]] | None = None
                   ) -> tuple[np.ndarray, list[str]]:
    """Object features (M,) and their names at one instant (the task frame at ``hand_pos``).

    ``parts``: slot → the object's cloud (object frame) labelled with the task's affordance
    parts (:meth:`Task.feature_parts`); ``poses``: slot → (4, 4). Without ``part_map`` these are
    exactly the training features (:func:`skillprior.features.object_features`: the whole
    object, then each affordance part). ``part_map``: slot → for each of the skill's extracted
    parts (after the whole, which is always first) the index into ``("whole", *affordance
    parts)`` of the part whose points stand for it (None or 0: the whole object) — the mapping
    for skills trained on extracted parts (HOOK: a part detector would go here).
    """
    hand = np.asarray(hand_pos, dtype=np.float64)[None]
    slots = sorted(parts, key=slot_index)
    if slots != [f"o{k + 1}" for k in range(len(slots))]:
        raise ValueError(f"parts: expected the slots o1 .. o{len(slots)}, got {sorted(parts)}")
    if part_map is None:
        objs = [ObjectParts(poses_to_xyzwxyz(np.asarray(poses[s])[None]), parts[s].points,
                            parts[s].labels, len(parts[s].part_names)) for s in slots]
        values, infos = object_features(hand, objs, 0, 0)
        return values, [i.name for i in infos]
    values, names = [], []
    for k, slot in enumerate(slots):
        world = transform_points(np.asarray(poses[slot]), parts[slot].points)
        for i, g in enumerate([None, *part_map[slot]]):
            pts = world if not g else world[parts[slot].labels == g - 1]
            if len(pts) == 0:
                pts = world
            centre, extent = part_box(pts)
            values.append(np.concatenate([centre - hand[0], extent]))
            names += [feature_name(kind, k + 1, i + 1, a) for kind in KINDS for a in AXES]
    return np.concatenate(values), names

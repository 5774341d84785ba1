"""The per-frame arrays both exports write (robomimic, LeRobot), from one demo of a task file.

Units and frames (for every export)
-----------------------------------
Metres, seconds and radians. Every position and orientation is in the robot's ``base_link``.
Quaternions are **xyzw** (scalar last, the convention of robosuite, robomimic and SciPy); the
task file stores wxyz, so the exports convert (``q_xyzw = q_wxyz[[1, 2, 3, 0]]``). A pose is
``xyz + xyzw`` (7).

Arrays of one demo of T samples (:func:`demo_arrays`)
-----------------------------------------------------
* ``hand_pos`` (T, 3), ``hand_quat`` (T, 4 xyzw): the tool frame.
* ``joint_pos`` (T, J): the robot's joints in the demo's ``joint_names`` order (the PR2's 8:
  torso lift + 7 arm joints); left out where the demos record none (J = 0). Every demo must
  record the same number (:func:`joint_count`), since both formats need one shape.
* ``<slot>_pos`` (T, 3), ``<slot>_quat`` (T, 4 xyzw): each object's true pose (slots ``o1`` ..
  ``oK``, ``o1`` the held object).
* ``<slot>_points`` (T, N, 3): the object's point-cloud model resampled to N points
  (:data:`POINT_COUNT` by default) and moved by its pose at every sample, so in ``base_link``.
  Resampling (:func:`resample_indices`): N of the model's P points drawn without replacement when
  P >= N, else all P (in order) followed by N - P drawn with replacement; the draw comes from
  ``numpy.random.default_rng([seed, demo.seed, k])`` (k the slot's number), so one seed gives
  the same points every time, and the same rows of the model at every sample of a demo.
* only in a file with the head Kinect's records (every demo has them, or none):
  ``<slot>_tracked_pos`` (T, 3), ``<slot>_tracked_quat`` (T, 4 xyzw), the pose perception
  estimated at every sample, and ``<slot>_perceived_points`` (T, N, 3), perception's own
  (single-view) model resampled the same way (from ``[seed, demo.seed, k, 1]``) and moved by the
  tracked pose: what the robot saw, beside the truth above.
* ``skill_index`` (T,) int64: the index into the task's ``skills`` of the segment holding the
  sample (where two segments share their boundary sample, the later skill), -1 outside every
  segment.
* ``actions`` (T, 7): the next hand pose, absolute, ``xyz + xyzw`` in ``base_link``: what a pose
  controller replays (row t is the pose at t + 1; the last row repeats the final pose).
* ``rewards`` (T,), ``dones`` (T,): 1 at the last sample (a successful demonstration), else 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skillprior.data.demonstration import Demo, TaskData
from skillprior.geometry import quat_to_matrix

__all__ = ["POINT_COUNT", "FrameArrays", "demo_arrays", "joint_count", "joint_names",
           "missing_extra", "object_slots", "resample_indices", "skill_index", "xyzw"]

POINT_COUNT = 512
"""Points per object cloud in the exports (a fixed count: both formats need fixed shapes)."""


def missing_extra(package: str, extra: str) -> ImportError:
    """The error for an optional dependency of an export that is not installed."""
    return ImportError(f"the {extra} export needs the package {package!r}, which is not "
                       f"installed: pip install 'skillprior[{extra}]'")


def xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) wxyz -> xyzw."""
    q = np.asarray(q_wxyz)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def resample_indices(n_points: int, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count,) int64 row indices into a cloud of ``n_points``: without replacement when there
    are enough points, else every point once and the rest drawn with replacement."""
    if n_points < 1:
        raise ValueError(f"a cloud of {n_points} points cannot be resampled")
    if count < 1:
        raise ValueError(f"point count must be >= 1, got {count}")
    if n_points >= count:
        return np.sort(rng.choice(n_points, size=count, replace=False)).astype(np.int64)
    extra = rng.choice(n_points, size=count - n_points, replace=True)
    return np.concatenate([np.arange(n_points), extra]).astype(np.int64)


def skill_index(segments: dict[str, tuple[int, int]], skills: list[str], T: int) -> np.ndarray:
    """(T,) int64: the skill (index into ``skills``) whose segment holds each sample; -1 none."""
    out = np.full(T, -1, dtype=np.int64)
    for k, name in enumerate(skills):  # in execution order: a later skill wins a shared sample
        if name in segments:
            s, e = segments[name]
            out[s:e + 1] = k
    return out


def object_slots(data: TaskData) -> list[str]:
    """The object slots of a task file (``o1`` .. ``oK``), in order."""
    return sorted(data.demos[0].objects, key=lambda k: int(k[1:])) if data.demos else []


def _moved(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(T, N, 3): ``points`` (N, 3) in the object frame moved by each pose (T, 7 xyz + wxyz)."""
    R = quat_to_matrix(pose[:, 3:])  # (T, 3, 3)
    return np.einsum("tij,nj->tni", R, points) + pose[:, None, :3]


def joint_count(data: TaskData) -> int:
    """The number of joints every demo of ``data`` records; `ValueError` if they differ."""
    counts = sorted({len(d.joint_names) for d in data.demos})
    if len(counts) > 1:
        raise ValueError(f"the demos record different numbers of joints ({counts}); an export "
                         f"needs one shape for every demo")
    return counts[0] if counts else 0


def joint_names(data: TaskData) -> list[str]:
    """The demos' joint names if they all share them, else ``joint_0`` .. ``joint_<J-1>``
    (e.g. the PR2's right and left arms)."""
    names = {tuple(d.joint_names) for d in data.demos}
    return list(names.pop()) if len(names) == 1 else [
        f"joint_{i}" for i in range(joint_count(data))]


@dataclass
class FrameArrays:
    """One demo's export arrays (see the module docstring); float64, int64."""

    obs: dict[str, np.ndarray]  # key -> (T, ...)
    actions: np.ndarray  # (T, 7)
    rewards: np.ndarray  # (T,)
    dones: np.ndarray  # (T,) int64
    time: np.ndarray  # (T,) seconds from the demo's first sample
    model_rows: dict[str, np.ndarray] = field(default_factory=dict)  # slot[_perceived] -> (N,)

    @property
    def length(self) -> int:
        return int(self.actions.shape[0])


def demo_arrays(demo: Demo, skills: list[str], count: int = POINT_COUNT,
                seed: int = 0) -> FrameArrays:
    """The export arrays of ``demo`` (its clouds resampled to ``count`` points, drawn from
    ``[seed, demo.seed, k]``)."""
    T = demo.time.shape[0]
    hand_quat = xyzw(demo.hand_quat)
    obs = {"hand_pos": demo.hand_pos.copy(), "hand_quat": hand_quat}
    if demo.joint_pos.shape[1]:
        obs["joint_pos"] = demo.joint_pos.copy()
    rows = {}
    for slot in sorted(demo.objects, key=lambda k: int(k[1:])):
        o = demo.objects[slot]
        obs[f"{slot}_pos"] = o.pose[:, :3].copy()
        obs[f"{slot}_quat"] = xyzw(o.pose[:, 3:])
        idx = resample_indices(o.points.shape[0], count,
                               np.random.default_rng([int(seed), int(demo.seed), int(slot[1:])]))
        rows[slot] = idx
        obs[f"{slot}_points"] = _moved(o.points[idx], o.pose)
        seen = o.perceived
        if seen is not None:
            obs[f"{slot}_tracked_pos"] = seen.pose[:, :3].copy()
            obs[f"{slot}_tracked_quat"] = xyzw(seen.pose[:, 3:])
            idx = resample_indices(seen.model_points.shape[0], count, np.random.default_rng(
                [int(seed), int(demo.seed), int(slot[1:]), 1]))
            rows[f"{slot}_perceived"] = idx
            obs[f"{slot}_perceived_points"] = _moved(seen.model_points[idx], seen.pose)
    obs["skill_index"] = skill_index(demo.segments, skills, T)
    pose = np.concatenate([demo.hand_pos, hand_quat], axis=1)
    actions = np.concatenate([pose[1:], pose[-1:]], axis=0)
    done = np.zeros(T, dtype=np.int64)
    done[-1] = 1
    return FrameArrays(obs=obs, actions=actions, rewards=done.astype(np.float64), dones=done,
                      time=demo.time - demo.time[0], model_rows=rows)

"""A folder of recorded depth frames: what a robot's recorder writes and perception reads.

Layout (every pose a 4×4 matrix in the robot's ``base_link``, row-major nested lists; metres,
radians, seconds)::

    folder/
      meta.json          the recording (below)
      trajectory.npz     time (T,) s, hand (T, 4, 4) the gripper's tool frame by forward
                         kinematics, joint_pos (T, J) the arm chain's joints (optional)
      frames/*.npy       one depth picture each: (H, W) float metres along the optical axis
                         (or uint16, times ``depth_scale``), 0 = no return

``meta.json``::

    {"task": "place", "skills": ["place"], "segments": {"place": [0, 120]},
     "intrinsics": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]],   # pixel centres at integer + 0.5
     "depth_scale": 1.0,                                    # depth file units -> metres
     "held": "o1", "arm": "right", "joint_names": [...],    # joint_pos's columns
     "objects": {"o1": {"name": "cup", "role": "grasped"}, "o2": {...}, ...},
     "seeds": {"o2": [x, y, z],                             # per object not held, at the first
               "o3": {"box": [[x0, y0, z0], [x1, y1, z1]]}}, # frame: a point on or in it (a
                                                            # click) or an axis-aligned box
                                                            # (min and max corners) around it
     "frames": [{"index": 0, "depth": "frames/000000.npy",
                 "camera_pose": T_base_camera,              # optical frame, OpenCV axes
                 "joints": {"head_tilt_joint": 0.7, ...}},  # every joint (the self filter's)
                ...],                                       # indices into trajectory, from 0
     "model_view": {"depth": "frames/model_view.npy", "camera_pose": ..., "joints": {...},
                    "seed": [x, y, z]}}                     # the held object alone on the
                                                            # table; "seed" (a point or a box,
                                                            # in that picture) optional

:func:`read_frames_folder` checks it and returns a :class:`RecordedFrames` (each picture a
:class:`~skillprior.data.frames.Frame` with its points from the depth; each seed (3,) a point
or (2, 3) a box's min and max corners: :func:`seed_array`; two objects' boxes must not overlap);
:func:`write_frames_folder` writes one (atomically: a temporary folder renamed into place).
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skillprior.data.demonstration import DatasetError
from skillprior.data.frames import Frame

__all__ = ["RecordedFrames", "depth_frame", "read_frames_folder", "seed_array", "seed_json",
           "write_frames_folder"]


@dataclass(frozen=True)
class RecordedFrames:
    """One recorded demonstration's depth pictures and what perceiving them needs.

    ``frames``: (sample index, Frame) increasing from 0; ``joints``: per frame every joint's
    position; ``model_view``: (held slot, Frame) and ``model_view_joints``, ``model_view_seed``
    ((3,), (2, 3) or None); ``time`` (T,), ``hand`` (T, 4, 4), ``joint_pos`` (T, J) or None;
    ``seeds``: slot → (3,) a point or (2, 3) a box (min, max corners); ``objects``: slot →
    {"name", "role"}; ``meta``: the rest of
    meta.json (task, skills, segments, arm, joint_names).
    """

    frames: Sequence[tuple[int, Frame]]
    joints: Sequence[Mapping[str, float]]
    model_view: tuple[str, Frame]
    model_view_joints: Mapping[str, float]
    model_view_seed: np.ndarray | None
    time: np.ndarray
    hand: np.ndarray
    joint_pos: np.ndarray | None
    held: str
    seeds: Mapping[str, np.ndarray]
    objects: Mapping[str, Mapping[str, str]]
    meta: Mapping = field(default_factory=dict)


def _pose(value, what: str) -> np.ndarray:
    T = np.asarray(value, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all() or not np.allclose(T[3], [0, 0, 0, 1]):
        raise DatasetError(f"{what}: expected a 4x4 pose matrix, got shape {T.shape}")
    if not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-5):
        raise DatasetError(f"{what}: its rotation is not orthonormal")
    return T


def seed_array(value, what: str) -> np.ndarray:
    """A seed from meta.json: ``[x, y, z]`` (a point) -> (3,), ``{"box": [[x0, y0, z0],
    [x1, y1, z1]]}`` (an axis-aligned box, min and max corners) -> (2, 3); anything else, or a
    box whose min is not below its max on every axis, raises DatasetError naming ``what``."""
    if isinstance(value, Mapping):
        if set(value) != {"box"}:
            raise DatasetError(f"{what}: a seed is [x, y, z] or {{\"box\": [[x0, y0, z0], "
                               f"[x1, y1, z1]]}}, got the keys {sorted(value)}")
        try:
            box = np.asarray(value["box"], dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise DatasetError(f"{what}: box is not numbers ({err})") from err
        if box.shape != (2, 3) or not np.isfinite(box).all():
            raise DatasetError(f"{what}: box must be [[x0, y0, z0], [x1, y1, z1]] finite, got "
                               f"{value['box']!r}")
        if not (box[0] < box[1]).all():
            raise DatasetError(f"{what}: box's min {box[0].tolist()} must be below its max "
                               f"{box[1].tolist()} on every axis")
        return box
    try:
        point = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise DatasetError(f"{what}: a seed point is [x, y, z] ({err})") from err
    if point.shape != (3,) or not np.isfinite(point).all():
        raise DatasetError(f"{what}: a seed is [x, y, z] or {{\"box\": [[x0, y0, z0], "
                           f"[x1, y1, z1]]}}, got {value!r}")
    return point


def seed_json(seed: np.ndarray):
    """meta.json's form of a seed (:func:`seed_array`'s inverse)."""
    a = np.asarray(seed, dtype=np.float64)
    return {"box": a.tolist()} if a.shape == (2, 3) else a.tolist()


def _check_boxes(seeds: Mapping[str, np.ndarray]) -> None:
    boxes = [(k, v) for k, v in seeds.items() if v.shape == (2, 3)]
    for (a, p), (b, q) in itertools.combinations(boxes, 2):
        if (np.maximum(p[0], q[0]) < np.minimum(p[1], q[1])).all():
            raise DatasetError(f"seeds: the boxes of {a!r} and {b!r} overlap (each box must "
                               "hold one object)")


def depth_frame(depth: np.ndarray, intrinsics: np.ndarray, T_base_camera: np.ndarray) -> Frame:
    """A :class:`Frame` from one depth picture (H, W) metres (0: no return): its points from
    the depth along each pixel centre's ray; no colour, segmentation 0."""
    depth = np.asarray(depth, dtype=np.float64)
    H, W = depth.shape
    K = np.asarray(intrinsics, dtype=np.float64)
    u = (np.arange(W) + 0.5 - K[0, 2]) / K[0, 0]
    v = (np.arange(H) + 0.5 - K[1, 2]) / K[1, 1]
    valid = np.isfinite(depth) & (depth > 0)
    depth = np.where(valid, depth, 0.0)
    cam = np.stack([np.broadcast_to(u[None], (H, W)), np.broadcast_to(v[:, None], (H, W)),
                    np.ones((H, W))], axis=-1) * depth[..., None]
    points = cam @ T_base_camera[:3, :3].T + T_base_camera[:3, 3]
    points[~valid] = 0.0
    return Frame(color=None, points=points, depth=depth, valid=valid,
                 segmentation=np.zeros((H, W), np.int64), T_base_camera=T_base_camera,
                 intrinsics=K)


def _depth(root: Path, rel: str, scale: float, what: str) -> np.ndarray:
    path = root / rel
    if not path.is_file():
        raise DatasetError(f"{what}: depth file {path} not found")
    d = np.load(path, allow_pickle=False)
    if d.ndim != 2:
        raise DatasetError(f"{what}: depth must be (H, W), got {d.shape} in {path}")
    return d.astype(np.float64) * scale


def read_frames_folder(src: str | Path) -> RecordedFrames:
    """The recording in the folder ``src`` (layout in the module docstring); a missing or bad
    entry raises :class:`~skillprior.data.DatasetError` naming it."""
    root = Path(src)
    try:
        meta = json.loads((root / "meta.json").read_text())
    except FileNotFoundError as err:
        raise DatasetError(f"{root}: no meta.json (not a frames folder)") from err
    except json.JSONDecodeError as err:
        raise DatasetError(f"{root}/meta.json: not JSON ({err})") from err
    for key in ("intrinsics", "held", "objects", "seeds", "frames", "model_view"):
        if key not in meta:
            raise DatasetError(f"{root}/meta.json: missing {key!r}")
    K = np.asarray(meta["intrinsics"], dtype=np.float64)
    if K.shape != (3, 3) or not (K[0, 0] > 0 and K[1, 1] > 0):
        raise DatasetError(f"intrinsics: expected a 3x3 pinhole matrix, got {K.tolist()}")
    scale = float(meta.get("depth_scale", 1.0))
    try:
        traj = np.load(root / "trajectory.npz", allow_pickle=False)
    except FileNotFoundError as err:
        raise DatasetError(f"{root}: no trajectory.npz") from err
    time, hand = np.asarray(traj["time"], np.float64), np.asarray(traj["hand"], np.float64)
    joint_pos = np.asarray(traj["joint_pos"], np.float64) if "joint_pos" in traj else None
    if hand.shape != (len(time), 4, 4) or np.any(np.diff(time) <= 0):
        raise DatasetError(f"trajectory.npz: time must be (T,) increasing and hand (T, 4, 4); "
                           f"got {time.shape} and {hand.shape}")
    frames, joints = [], []
    for i, entry in enumerate(meta["frames"]):
        what = f"frames[{i}]"
        t = int(entry["index"])
        if not 0 <= t < len(time):
            raise DatasetError(f"{what}: index {t} outside the trajectory's {len(time)} samples")
        T = _pose(entry["camera_pose"], f"{what}.camera_pose")
        frames.append((t, depth_frame(_depth(root, entry["depth"], scale, what), K, T)))
        if "joints" not in entry:
            raise DatasetError(f"{what}: missing 'joints' (the self filter needs them)")
        joints.append({str(k): float(v) for k, v in entry["joints"].items()})
    if not frames or frames[0][0] != 0 or any(b[0] <= a[0] for a, b in itertools.pairwise(frames)):
        raise DatasetError("frames: indices must start at 0 and increase")
    mv = meta["model_view"]
    held = str(meta["held"])
    if held not in meta["objects"]:
        raise DatasetError(f"held {held!r} is not one of the objects {sorted(meta['objects'])}")
    view = depth_frame(_depth(root, mv["depth"], scale, "model_view"), K,
                       _pose(mv["camera_pose"], "model_view.camera_pose"))
    if not isinstance(meta["seeds"], Mapping):
        raise DatasetError(f"seeds: expected object -> seed, got {type(meta['seeds']).__name__}")
    seeds = {str(k): seed_array(v, f"seeds.{k}") for k, v in meta["seeds"].items()}
    _check_boxes(seeds)
    missing = sorted(set(meta["objects"]) - set(seeds) - {held})
    if missing:
        raise DatasetError(f"seeds: none for {missing} (every object not held needs one)")
    rest = {k: v for k, v in meta.items() if k not in ("frames", "model_view", "seeds")}
    return RecordedFrames(
        frames=frames, joints=joints, model_view=(held, view),
        model_view_joints={str(k): float(v) for k, v in mv.get("joints", {}).items()},
        model_view_seed=None if mv.get("seed") is None
        else seed_array(mv["seed"], "model_view.seed"),
        time=time, hand=hand, joint_pos=joint_pos, held=held, seeds=seeds,
        objects={k: dict(v) for k, v in meta["objects"].items()}, meta=rest)


def write_frames_folder(out: str | Path, *, frames: Sequence[tuple[int, np.ndarray, np.ndarray,
                                                                    Mapping[str, float]]],
                        model_view: tuple[np.ndarray, np.ndarray, Mapping[str, float]],
                        intrinsics: np.ndarray, time: np.ndarray, hand: np.ndarray,
                        held: str, seeds: Mapping[str, np.ndarray],
                        objects: Mapping[str, Mapping[str, str]],
                        model_view_seed: np.ndarray | None = None,
                        joint_pos: np.ndarray | None = None, **meta) -> Path:
    """Write a frames folder at ``out`` (replaced if it exists): ``frames`` (index, depth (H, W)
    metres, T_base_camera, joints) per picture, ``model_view`` (depth, T_base_camera, joints);
    ``seeds`` and ``model_view_seed``: each (3,) a point or (2, 3) a box (min, max corners);
    ``meta``: more meta.json keys (task, skills, segments, arm, joint_names). Seeds that
    :func:`read_frames_folder` would refuse raise DatasetError, and nothing is written."""
    checked = {str(k): seed_array(seed_json(v), f"seeds.{k}") for k, v in seeds.items()}
    _check_boxes(checked)
    if model_view_seed is not None:
        seed_array(seed_json(model_view_seed), "model_view.seed")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=out.name + ".", suffix=".tmp"))
    try:
        (tmp / "frames").mkdir()
        entries = []
        for t, depth, T, joints in frames:
            rel = f"frames/{int(t):06d}.npy"
            np.save(tmp / rel, np.asarray(depth, np.float32))
            entries.append({"index": int(t), "depth": rel,
                            "camera_pose": np.asarray(T, float).tolist(),
                            "joints": {k: float(v) for k, v in joints.items()}})
        depth, T, joints = model_view
        np.save(tmp / "frames/model_view.npy", np.asarray(depth, np.float32))
        mv = {"depth": "frames/model_view.npy", "camera_pose": np.asarray(T, float).tolist(),
              "joints": {k: float(v) for k, v in joints.items()},
              "seed": None if model_view_seed is None else seed_json(model_view_seed)}
        doc = {**meta, "intrinsics": np.asarray(intrinsics, float).tolist(), "depth_scale": 1.0,
               "held": held, "objects": {k: dict(v) for k, v in objects.items()},
               "seeds": {k: seed_json(v) for k, v in seeds.items()},
               "frames": entries, "model_view": mv}
        (tmp / "meta.json").write_text(json.dumps(doc, indent=1))
        arrays = {"time": np.asarray(time, float), "hand": np.asarray(hand, float)}
        if joint_pos is not None:
            arrays["joint_pos"] = np.asarray(joint_pos, float)
        np.savez(tmp / "trajectory.npz", **arrays)
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out

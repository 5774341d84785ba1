"""The dataset file: one HDF5 file per task, laid out like robomimic's (issue 3 §5).

The demonstrator writes one file per task (place, push, tilt, cut, pour, wipe) holding every
demonstration of it: the robot's joint and hand trajectories, each object's pose trajectory and
point-cloud model with ground-truth parts, the skill segments, and the ground-truth relevance of
the features (which object part's position/length along which axis the demonstrator's rule used).

API
---
* ``ObjectTrack``, ``Demo``, ``TaskData``: the in-memory form (fields documented below).
* ``write_task(path, data) -> Path``: validates ``data`` (raising `DatasetError` before touching
  the disk), writes it to a temporary file in the destination's directory, checks that file,
  fsyncs it and ``os.replace``-s it onto ``path``. A crash never leaves a half-written file under
  ``path``: the old file (if any) stays intact; a hard kill can leave a hidden
  ``.<name>.<pid>.<hex>.tmp`` next to it, which nothing reads.
* ``read_task(path) -> TaskData``: reads and validates; raises `DatasetError` listing every
  problem. Arrays come back exactly as written, as float64 / int64.
* ``validate(path) -> list[str]``: the problems found (empty if the file is fine); never raises
  for a bad file.
* ``DatasetError(ValueError)``: ``str(err)`` names the file, the demo and the key, e.g.
  ``"demos.h5: data/demo_3/hand_pos has shape (120, 2), expected (T, 3)"``; ``err.problems``
  is the list of all problems.
* ``DatasetLockedError(BlockingIOError)``: raised by ``read_task`` and ``validate`` when another
  process holds the file open for writing (HDF5's file lock). The file is not checked, so this
  is no verdict on it: not a ``DatasetError``, and a caller that sets invalid files aside
  (``except DatasetError``) leaves it alone.
* ``package_versions() -> dict``: what the writer records.

HDF5 layout (format "skillprior.task", version 3)
-------------------------------------------------
::

    /
    └── data                        attrs: format="skillprior.task", format_version=3,
        │                                  task (str), skills (JSON list), relevance (JSON),
        │                                  seed (int64), attrs (JSON, generator settings),
        │                                  package_versions (JSON), num_demos, total (Σ T),
        │                                  checksum (str, see below)
        ├── demo_0                  attrs: num_samples (=T), segments (JSON {skill: [s, e]}),
        │   │                              object_set (int64), arm ("right"|"left"),
        │   │                              seed (int64), joint_names (JSON list, 8)
        │   ├── time        (T,)    float64  seconds, strictly increasing, every step <= 1/30 s
        │   ├── joint_pos   (T, 8)  float64  torso lift + 7 arm joints, pytorch-kinematics order
        │   ├── hand_pos    (T, 3)  float64  tool frame position in base_link
        │   ├── hand_quat   (T, 4)  float64  tool frame orientation, wxyz, unit
        │   └── objects
        │       ├── o1              attrs: name (catalogue name), role, part_names (JSON list)
        │       │   ├── pose     (T, 7)  float64  xyz + wxyz (unit) of the object in base_link
        │       │   ├── points   (P, 3)  float64  point-cloud model in the object frame
        │       │   ├── normals  (P, 3)  float64  unit normals
        │       │   ├── gt_part  (P,)    int64    index into part_names, -1 = unknown
        │       │   └── perceived            (optional: what the head Kinect made of it)
        │       │       ├── model_points  (Q, 3) float64  single-view model, object frame
        │       │       ├── model_normals (Q, 3) float64  unit normals
        │       │       ├── model_gt_part (Q,)   int64    part per point (scoring), -1 unknown
        │       │       ├── model_kind    (Q,)   int64    0 seen, 1 side, 2 bottom (extruded),
        │       │       │                                 3 stand-in (no segment: fused model)
        │       │       ├── pose          (T, 7) float64  estimated pose at every sample
        │       │       ├── frame_pose    (F, 7) float64  estimated pose at the Kinect frames
        │       │       ├── lost          (F,)   int64    1: no measurement, pose carried on
        │       │       ├── fitness       (F,)   float64  share of the segment the model explains
        │       │       ├── iou           (F,)   float64  segmentation IoU (Hungarian matching)
        │       │       └── visible       (F,)   int64    pixels that truly saw the object
        │       ├── o2 ...
        │       └── o3 ...
        │   └── kinect                  (optional) attrs: settings (JSON: noise, segmentation,
        │       │                              extrusion, tracker parameters)
        │       ├── frame_index  (F,)    int64    sample index of each frame, increasing
        │       ├── camera_pose  (F, 7)  float64  T_base_camera (optical frame), xyz + wxyz
        │       ├── table_plane  (F, 4)  float64  fitted table: unit normal (up), offset d
        │       ├── cloud_points (S, 3)  float64  segmented points above the table, base_link
        │       ├── cloud_frame  (S,)    int64    frame of each point, in [0, F)
        │       └── cloud_object (S,)    int64    object of each point (0 = o1, ...), -1 none
        ├── demo_1 ...
        └── demo_<N-1>

Demos are numbered from 0 without gaps; objects are ``o1`` .. ``oK`` without gaps (``o1`` the
held object), the same keys in every demo. Every array is stored chunked with a fletcher32
checksum (arrays with >= 1024 elements also with shuffle + gzip level 4; a smaller one is one
chunk), so a flipped bit in any array fails its read. ``data`` attribute ``checksum`` is the
SHA-256 of every attribute of the file and every array's name, dtype, shape and checksum flag:
a flipped bit in an attribute (a seed, a coefficient) or an array's header is caught too. The
integrity problems (a checksum that does not match, an array stored without one) are reported
when the values themselves pass every check below (an edit that breaks a value is reported as
that value's problem). Files of versions 1 and 2 (written before the head-Kinect records) are
refused with an error that says to generate them again. Nothing records a time stamp, so the
same data gives the same array contents (and in practice the same bytes) every time.

``kinect`` and ``perceived`` go together: a demo has either both (the frames, and every object's
perceived model and poses) or neither, and so does every demo of a file.

Values checked (on write and on read)
-------------------------------------
* every array finite (no NaN/inf), of the shape above; T >= 2, P >= 1;
* ``time`` strictly increasing with every step <= 1/30 s (>= 30 Hz, relative slack 1e-6);
* quaternions (``hand_quat``, ``pose[:, 3:]``) and ``normals`` of unit norm within 1e-5 (the
  writer does not renormalise);
* ``gt_part`` integers in [-1, len(part_names)); ``part_names`` unique strings;
* ``segments``: exactly one per skill of ``TaskData.skills``, ``0 <= start <= end <= T - 1``,
  starts and ends non-decreasing in skill order (consecutive skills may share a boundary index);
* ``relevance``: skill (one of ``skills``) -> component ("x", "y", "z") -> list of terms
  ``{"object": "o<k>" (an object of the demos), "part": str, "kind": "pos"|"len",
  "axis": "x"|"y"|"z", "coef": finite number}`` (extra keys in a term are kept);
* ``kinect``: ``frame_index`` strictly increasing in [0, T − 1]; quaternions and plane normals
  unit; ``cloud_frame`` in [0, F), ``cloud_object`` in [−1, K); ``perceived``: shapes as above,
  ``lost`` 0 or 1, ``fitness`` and ``iou`` in [0, 1], ``visible`` >= 0, ``model_kind`` 0 .. 3;
* ``arm`` "right" or "left"; ``joint_names`` 8 unique strings; seeds and ``object_set`` integers
  in int64's range; ``task``, object ``name`` and ``role`` non-empty strings (``role`` is free
  text: the demonstrator uses "grasped", "target", "distractor", "tool", "support").

``attrs`` is free-form JSON for the reader of this module; `skillprior.sim.teach.generate` writes
the
generator's settings there and, under ``"environment"``, the scene's static surfaces that are no
objects (the table: ``{"table": {"shape": "box", "frame": "base_link", "centre": [3],
"size": [3], "faces": [...]}}``, read by `skillprior.perception.environment`). Files without it
stay valid (their readers assume no environment).

JSON-stored values come back normalised: tuples as lists, numpy scalars/arrays as Python
numbers/lists (``segments`` come back as tuples of ints). ``attrs`` must be strict JSON (str keys,
finite floats). On reading, ``TaskData.attrs`` holds what was written plus the key
``"package_versions"`` (numpy, h5py, torch, sapien, skillprior when installed, hdf5, python) that
the writer adds, overwriting any such key of its input.
"""

from __future__ import annotations

import errno
import hashlib
import importlib.metadata
import json
import math
import os
import platform
import re
import secrets
from collections.abc import Callable
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "DatasetError",
    "DatasetLockedError",
    "Demo",
    "KinectFrames",
    "ObjectTrack",
    "PerceivedObject",
    "TaskData",
    "package_versions",
    "read_task",
    "validate",
    "write_task",
]

FORMAT = "skillprior.task"
FORMAT_VERSION = 3
READ_VERSIONS = (3,)
"""Versions :func:`read_task` understands (1 and 2 predate the head-Kinect records: refused)."""
OLD_VERSIONS = (1, 2)
KINDS_OF_MODEL_POINT = (0, 1, 2, 3)  # seen, side, bottom, stand-in (not segmented)
CHECKSUM_ATTR = "checksum"
N_JOINTS = 8
MIN_RATE_HZ = 30.0
UNIT_TOL = 1e-5
COMPRESS_MIN_SIZE = 1024
ARMS = ("right", "left")
COMPONENTS = ("x", "y", "z")
KINDS = ("pos", "len")
_PACKAGES = ("numpy", "h5py", "torch", "sapien", "skillprior")
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1
_DEMO_RE = re.compile(r"demo_(0|[1-9][0-9]*)")
_OBJ_RE = re.compile(r"o([1-9][0-9]*)")


class DatasetError(ValueError):
    """A dataset file is missing, unreadable, foreign, truncated or holds invalid values."""

    def __init__(self, message: str, problems: list[str] | None = None):
        super().__init__(message)
        self.problems = list(problems) if problems else [message]


class DatasetLockedError(BlockingIOError):
    """The file is held open for writing by another process (HDF5 file locking); not checked."""


@dataclass
class ObjectTrack:
    """One object of a demonstration.

    ``role`` is free text; the demonstrator uses "grasped" (the held object, always ``o1``),
    "target" (the object acted upon), "distractor", "tool", "support".
    """

    name: str  # catalogue name, e.g. "cup"
    role: str  # "grasped" | "target" | "distractor" | "tool" ... free text
    pose: np.ndarray  # (T, 7) float64, xyz + wxyz of the object frame in base_link
    points: np.ndarray  # (P, 3) float64, point-cloud model in the object frame
    normals: np.ndarray  # (P, 3) float64 unit normals
    gt_part: np.ndarray  # (P,) int64 ground-truth part index per point (-1 = unknown)
    part_names: list[str]  # names of the ground-truth parts, indexed by gt_part
    perceived: PerceivedObject | None = None  # what the head Kinect made of it (version 3)


@dataclass
class PerceivedObject:
    """An object as perception saw it (F head-Kinect frames, T samples).

    The model is perception's own (the single-view model: the first view's segmented points
    extruded down to the table), in the object's frame; ``pose`` and ``frame_pose`` are the
    estimated poses of that frame (tracked), beside ``ObjectTrack.pose``, the true ones.
    """

    model_points: np.ndarray  # (Q, 3) float64, in the object frame
    model_normals: np.ndarray  # (Q, 3) float64 unit
    model_gt_part: np.ndarray  # (Q,) int64 index into part_names (scoring only), -1 unknown
    model_kind: np.ndarray  # (Q,) int64: 0 seen, 1 side, 2 bottom (extruded), 3 stand-in*
    # *3: the object had no segment (too flat for the table-top segmentation): the fused model
    pose: np.ndarray  # (T, 7) float64 estimated xyz + wxyz at every sample
    frame_pose: np.ndarray  # (F, 7) float64 estimated at the Kinect frames
    lost: np.ndarray  # (F,) int64 1 where the tracker had no measurement (pose carried)
    fitness: np.ndarray  # (F,) float64 share of the frame's segment explained by the model
    iou: np.ndarray  # (F,) float64 segmentation IoU of the object (Hungarian matching)
    visible: np.ndarray  # (F,) int64 pixels that truly saw the object (scoring)


@dataclass
class KinectFrames:
    """The head-Kinect frames of a demonstration (F frames; S segmented points in all).

    ``cloud_*`` is every segmented point above the table (5 mm voxels) with its frame and the
    object it was assigned to (index into the demo's objects in key order o1, o2, ...; -1: a
    segment assigned to none). ``settings``: the noise model's, segmentation's, extrusion's and
    tracker's parameters (JSON).
    """

    frame_index: np.ndarray  # (F,) int64 sample indices, strictly increasing
    camera_pose: np.ndarray  # (F, 7) float64 T_base_camera (optical frame), xyz + wxyz
    table_plane: np.ndarray  # (F, 4) float64 unit normal (up) and offset: height n.p + d
    cloud_points: np.ndarray  # (S, 3) float64 in base_link
    cloud_frame: np.ndarray  # (S,) int64 in [0, F)
    cloud_object: np.ndarray  # (S,) int64 in [-1, K)
    settings: dict = field(default_factory=dict)


@dataclass
class Demo:
    """One demonstration: time series of the robot and the objects, and its skill segments."""

    time: np.ndarray  # (T,) seconds, strictly increasing, >= 30 Hz
    joint_pos: np.ndarray  # (T, 8) torso lift + 7 arm joints in pytorch-kinematics' order
    hand_pos: np.ndarray  # (T, 3) tool frame position in base_link
    hand_quat: np.ndarray  # (T, 4) wxyz
    objects: dict[str, ObjectTrack]  # "o1", "o2", "o3" in the task's object order
    segments: dict[str, tuple[int, int]]  # skill -> (start, end inclusive)
    object_set: int
    arm: str  # "right" | "left"
    seed: int
    joint_names: list[str]
    kinect: KinectFrames | None = None  # the head Kinect during the demo (version 3)


@dataclass
class TaskData:
    """All demonstrations of one task."""

    task: str  # "place" | "push" | "tilt" | "cut" | "pour" | "wipe"
    skills: list[str]  # in execution order, e.g. ["cut_prep", "cut"]
    demos: list[Demo]
    relevance: dict  # skill -> component -> list of {"object","part","kind","axis","coef"}
    seed: int
    attrs: dict = field(default_factory=dict)  # anything else (generator settings)


# --------------------------------------------------------------------------------------------
# problems


class _Problems:
    """Collects problems as "<file>: <key> <message>"."""

    def __init__(self, fname: str):
        self.fname = fname
        self.items: list[str] = []

    def add(self, key: str, msg: str) -> None:
        self.items.append(f"{self.fname}: {key} {msg}" if key else f"{self.fname}: {msg}")

    def error(self) -> DatasetError:
        if len(self.items) == 1:
            return DatasetError(self.items[0], self.items)
        msg = f"{len(self.items)} problems:\n  " + "\n  ".join(self.items)
        return DatasetError(msg, self.items)


def _shape_str(shape: tuple) -> str:
    return "(" + ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"


# --------------------------------------------------------------------------------------------
# coercion and value checks (shared by the writer and the reader)


def _float_array(x: Any, key: str, P: _Problems) -> np.ndarray | None:
    if x is None:
        P.add(key, "is missing")
        return None
    a = np.asarray(x)
    if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
        P.add(key, f"has dtype {a.dtype}, expected float64")
        return None
    return np.ascontiguousarray(a, dtype=np.float64)


def _int_array(x: Any, key: str, P: _Problems) -> np.ndarray | None:
    if x is None:
        P.add(key, "is missing")
        return None
    a = np.asarray(x)
    if a.dtype.kind not in "iu":
        P.add(key, f"has dtype {a.dtype}, expected int64")
        return None
    if a.size and a.dtype.kind == "u" and int(a.max()) > _INT64_MAX:
        P.add(key, "has values beyond int64's range")
        return None
    return np.ascontiguousarray(a, dtype=np.int64)


def _is_int(x: Any) -> bool:
    return isinstance(x, int | np.integer) and not isinstance(x, bool | np.bool_)


def _check_int(x: Any, key: str, P: _Problems) -> int | None:
    if x is None:
        P.add(key, "is missing")
        return None
    if not _is_int(x):
        P.add(key, f"is {x!r} ({type(x).__name__}), expected an integer")
        return None
    v = int(x)
    if not _INT64_MIN <= v <= _INT64_MAX:
        P.add(key, f"is {v}, beyond int64's range")
        return None
    return v


def _check_str(x: Any, key: str, P: _Problems, choices: tuple[str, ...] = ()) -> str | None:
    if x is None:
        P.add(key, "is missing")
        return None
    if not isinstance(x, str) or not x:
        P.add(key, f"is {x!r}, expected a non-empty string")
        return None
    if choices and x not in choices:
        P.add(key, f"is {x!r}, expected one of {', '.join(map(repr, choices))}")
        return None
    return x


def _check_str_list(x: Any, key: str, P: _Problems, n: int | None = None) -> list[str] | None:
    if x is None:
        P.add(key, "is missing")
        return None
    if isinstance(x, str) or not isinstance(x, list | tuple):
        P.add(key, f"is {x!r}, expected a list of strings")
        return None
    out = list(x)
    if not all(isinstance(s, str) and s for s in out):
        P.add(key, f"is {out!r}, expected a list of non-empty strings")
        return None
    if len(set(out)) != len(out):
        P.add(key, f"has repeated names: {out!r}")
        return None
    if n is not None and len(out) != n:
        P.add(key, f"has {len(out)} names, expected {n}")
        return None
    return out


def _jsonable(x: Any, key: str, P: _Problems) -> Any:
    """Normalise ``x`` to strict JSON values (tuples -> lists, numpy -> Python); report others."""
    if x is None or isinstance(x, bool | str):
        return x
    if isinstance(x, np.bool_):
        return bool(x)
    if _is_int(x):
        return int(x)
    if isinstance(x, float | np.floating):
        if not math.isfinite(float(x)):
            P.add(key, f"is {float(x)!r}, not finite (not valid JSON)")
        return float(x)
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist(), key, P)
    if isinstance(x, list | tuple):
        return [_jsonable(v, f"{key}[{i}]", P) for i, v in enumerate(x)]
    if isinstance(x, dict):
        out = {}
        for k, v in x.items():
            if not isinstance(k, str):
                P.add(key, f"has key {k!r} ({type(k).__name__}); JSON keys must be strings")
                continue
            out[k] = _jsonable(v, f"{key}[{k!r}]", P)
        return out
    P.add(key, f"holds {x!r} ({type(x).__name__}), which is not JSON serialisable")
    return None


def _check_shape(a: np.ndarray | None, expected: tuple, dims: dict[str, int], key: str,
                 P: _Problems) -> bool:
    """``expected`` holds ints and symbol names bound in ``dims``; report and return False."""
    if a is None:
        return False
    want = tuple(dims.get(e, -1) if isinstance(e, str) else e for e in expected)
    if a.ndim == len(want) and all(w < 0 or s == w for s, w in zip(a.shape, want, strict=True)):
        return True
    msg = f"has shape {_shape_str(a.shape)}, expected {_shape_str(expected)}"
    bound = [f"{e} = {dims[e]}" for e, n in zip(expected, a.shape, strict=False)
             if isinstance(e, str) and e in dims and dims[e] != n]
    if a.ndim == len(want) and bound:
        msg += " with " + ", ".join(bound)
    P.add(key, msg)
    return False


def _check_finite(a: np.ndarray, key: str, P: _Problems) -> bool:
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        P.add(key, f"has {int(bad.sum())} non-finite values "
                   f"(first {float(a[idx])!r} at index {idx})")
        return False
    return True


def _check_unit(a: np.ndarray, key: str, what: str, P: _Problems) -> None:
    err = np.abs(np.linalg.norm(a, axis=-1) - 1.0)
    bad = err > UNIT_TOL
    if bad.any():
        i = int(np.argmax(bad))
        P.add(key, f"has {int(bad.sum())} {what} that are not unit (first at row {i}, "
                   f"norm {np.linalg.norm(a[i]):.6g})")


def _coerce_object(o: Any, key: str, P: _Problems) -> ObjectTrack | None:
    if not isinstance(o, ObjectTrack):
        P.add(key, f"is {type(o).__name__}, expected ObjectTrack")
        return None
    return ObjectTrack(
        name=_check_str(o.name, f"{key} attribute 'name'", P),
        role=_check_str(o.role, f"{key} attribute 'role'", P),
        pose=_float_array(o.pose, f"{key}/pose", P),
        points=_float_array(o.points, f"{key}/points", P),
        normals=_float_array(o.normals, f"{key}/normals", P),
        gt_part=_int_array(o.gt_part, f"{key}/gt_part", P),
        part_names=_check_str_list(o.part_names, f"{key} attribute 'part_names'", P),
        perceived=None if o.perceived is None else _coerce_perceived(
            o.perceived, f"{key}/perceived", P),
    )


_PERCEIVED_FLOAT = ("model_points", "model_normals", "pose", "frame_pose", "fitness", "iou")
_PERCEIVED_INT = ("model_gt_part", "model_kind", "lost", "visible")
_KINECT_FLOAT = ("camera_pose", "table_plane", "cloud_points")
_KINECT_INT = ("frame_index", "cloud_frame", "cloud_object")


def _coerced_arrays(obj: Any, cls: type, floats: tuple[str, ...], ints: tuple[str, ...],
                    key: str, P: _Problems) -> dict[str, np.ndarray] | None:
    """``obj``'s float and int array fields, coerced (problems added to ``P``), or None (and a
    problem) when ``obj`` is not a ``cls``."""
    if not isinstance(obj, cls):
        P.add(key, f"is {type(obj).__name__}, expected {cls.__name__}")
        return None
    kw = {f: _float_array(getattr(obj, f), f"{key}/{f}", P) for f in floats}
    return kw | {f: _int_array(getattr(obj, f), f"{key}/{f}", P) for f in ints}


def _coerce_perceived(o: Any, key: str, P: _Problems) -> PerceivedObject | None:
    kw = _coerced_arrays(o, PerceivedObject, _PERCEIVED_FLOAT, _PERCEIVED_INT, key, P)
    return None if kw is None else PerceivedObject(**kw)


def _coerce_kinect(k: Any, key: str, P: _Problems) -> KinectFrames | None:
    kw = _coerced_arrays(k, KinectFrames, _KINECT_FLOAT, _KINECT_INT, key, P)
    if kw is None:
        return None
    settings = k.settings if k.settings is not None else {}
    if not isinstance(settings, dict):
        P.add(f"{key} attribute 'settings'", f"is {type(settings).__name__}, expected a dict")
        settings = {}
    return KinectFrames(**kw, settings=_jsonable(settings, f"{key} attribute 'settings'", P))


def _coerce_segments(segs: Any, key: str, P: _Problems) -> dict[str, tuple[int, int]] | None:
    if segs is None:
        P.add(key, "is missing")
        return None
    if not isinstance(segs, dict):
        P.add(key, f"is {type(segs).__name__}, expected a dict skill -> (start, end)")
        return None
    out = {}
    for name, se in segs.items():
        if (not isinstance(name, str) or isinstance(se, str | bytes)
                or not isinstance(se, list | tuple | np.ndarray) or len(se) != 2
                or not all(_is_int(v) for v in se)):
            P.add(key, f"entry {name!r}: {se!r} is not a pair of integers (start, end)")
            continue
        out[name] = (int(se[0]), int(se[1]))
    return out


def _coerce_demo(d: Any, key: str, P: _Problems) -> Demo | None:
    if not isinstance(d, Demo):
        P.add(key, f"is {type(d).__name__}, expected Demo")
        return None
    objects: dict[str, ObjectTrack] | None = None
    if d.objects is None:
        P.add(f"{key}/objects", "is missing")
    elif not isinstance(d.objects, dict):
        P.add(f"{key}/objects", f"is {type(d.objects).__name__}, expected a dict")
    else:
        objects = {}
        for name, o in d.objects.items():
            if not isinstance(name, str) or not _OBJ_RE.fullmatch(name):
                P.add(f"{key}/objects", f"has key {name!r}, expected 'o1', 'o2', ...")
                continue
            objects[name] = _coerce_object(o, f"{key}/objects/{name}", P)
    return Demo(
        time=_float_array(d.time, f"{key}/time", P),
        joint_pos=_float_array(d.joint_pos, f"{key}/joint_pos", P),
        hand_pos=_float_array(d.hand_pos, f"{key}/hand_pos", P),
        hand_quat=_float_array(d.hand_quat, f"{key}/hand_quat", P),
        objects=objects,
        segments=_coerce_segments(d.segments, f"{key} attribute 'segments'", P),
        object_set=_check_int(d.object_set, f"{key} attribute 'object_set'", P),
        arm=_check_str(d.arm, f"{key} attribute 'arm'", P, ARMS),
        seed=_check_int(d.seed, f"{key} attribute 'seed'", P),
        joint_names=_check_str_list(d.joint_names, f"{key} attribute 'joint_names'", P,
                                    N_JOINTS),
        kinect=None if d.kinect is None else _coerce_kinect(d.kinect, f"{key}/kinect", P),
    )


def _coerce_task(data: Any, P: _Problems) -> TaskData | None:
    """Convert arrays to float64/int64 and JSON values to plain Python, reporting what fails."""
    if not isinstance(data, TaskData):
        P.add("", f"expected TaskData, got {type(data).__name__}")
        return None
    demos = None
    if not isinstance(data.demos, list | tuple):
        P.add("data", f"demos is {type(data.demos).__name__}, expected a list of Demo")
    else:
        demos = [_coerce_demo(d, f"data/demo_{i}", P) for i, d in enumerate(data.demos)]
    attrs = data.attrs if data.attrs is not None else {}
    if not isinstance(attrs, dict):
        P.add("data attribute 'attrs'", f"is {type(attrs).__name__}, expected a dict")
        attrs = {}
    attrs = {k: v for k, v in attrs.items() if k != "package_versions"}
    return TaskData(
        task=_check_str(data.task, "data attribute 'task'", P),
        skills=_check_str_list(data.skills, "data attribute 'skills'", P),
        demos=demos,
        relevance=_jsonable(data.relevance, "data attribute 'relevance'", P),
        seed=_check_int(data.seed, "data attribute 'seed'", P),
        attrs=_jsonable(attrs, "data attribute 'attrs'", P),
    )


def _check_object(o: ObjectTrack, key: str, T: int | None, P: _Problems) -> None:
    dims = {} if T is None else {"T": T}
    if _check_shape(o.pose, ("T", 7), dims, f"{key}/pose", P) and _check_finite(
            o.pose, f"{key}/pose", P):
        _check_unit(o.pose[:, 3:], f"{key}/pose", "quaternions (columns 3:7)", P)
    shape_ok = _check_shape(o.points, ("P", 3), {}, f"{key}/points", P)
    if shape_ok:
        if o.points.shape[0] < 1:
            P.add(f"{key}/points", "is empty, expected at least one point")
            return
        _check_finite(o.points, f"{key}/points", P)
    dims = {"P": o.points.shape[0]} if shape_ok else {}
    if _check_shape(o.normals, ("P", 3), dims, f"{key}/normals", P) and _check_finite(
            o.normals, f"{key}/normals", P):
        _check_unit(o.normals, f"{key}/normals", "normals", P)
    if _check_shape(o.gt_part, ("P",), dims, f"{key}/gt_part", P) and o.part_names is not None:
        n = len(o.part_names)
        bad = (o.gt_part < -1) | (o.gt_part >= n)
        if bad.any():
            i = int(np.argmax(bad))
            P.add(f"{key}/gt_part", f"has {int(bad.sum())} indices outside [-1, {n}) (first "
                                    f"{int(o.gt_part[i])} at {i}; part_names has {n} names)")


def _check_range(a: np.ndarray, lo: float, hi: float, key: str, P: _Problems,
                 what: str = "values") -> None:
    bad = (a < lo) | (a > hi)
    if bad.any():
        i = np.unravel_index(int(np.argmax(bad)), a.shape)
        P.add(key, f"has {int(bad.sum())} {what} outside [{lo:g}, {hi:g}] (first "
                   f"{a[i].item()!r} at index {tuple(int(j) for j in i)})")


def _check_perceived(o: PerceivedObject, key: str, T: int | None, F: int | None,
                     n_parts: int | None, P: _Problems) -> None:
    dims: dict[str, int] = {} if T is None else {"T": T}
    if F is not None:
        dims["F"] = F
    if _check_shape(o.model_points, ("Q", 3), {}, f"{key}/model_points", P):
        if o.model_points.shape[0] < 1:
            P.add(f"{key}/model_points", "is empty, expected at least one point")
            return
        _check_finite(o.model_points, f"{key}/model_points", P)
        dims["Q"] = o.model_points.shape[0]
    if _check_shape(o.model_normals, ("Q", 3), dims, f"{key}/model_normals", P) and \
            _check_finite(o.model_normals, f"{key}/model_normals", P):
        _check_unit(o.model_normals, f"{key}/model_normals", "normals", P)
    if _check_shape(o.model_gt_part, ("Q",), dims, f"{key}/model_gt_part", P) and \
            n_parts is not None:
        _check_range(o.model_gt_part, -1, n_parts - 1, f"{key}/model_gt_part", P, "indices")
    if _check_shape(o.model_kind, ("Q",), dims, f"{key}/model_kind", P):
        bad = ~np.isin(o.model_kind, KINDS_OF_MODEL_POINT)
        if bad.any():
            P.add(f"{key}/model_kind", f"has {int(bad.sum())} values not in "
                                       f"{KINDS_OF_MODEL_POINT} (0 seen, 1 side, 2 bottom, "
                                       "3 stand-in)")
    for name, rows in (("pose", "T"), ("frame_pose", "F")):
        a = getattr(o, name)
        if _check_shape(a, (rows, 7), dims, f"{key}/{name}", P) and _check_finite(
                a, f"{key}/{name}", P):
            _check_unit(a[:, 3:], f"{key}/{name}", "quaternions (columns 3:7)", P)
    for name, lo, hi in (("lost", 0, 1), ("fitness", 0.0, 1.0), ("iou", 0.0, 1.0),
                         ("visible", 0, _INT64_MAX)):
        a = getattr(o, name)
        if _check_shape(a, ("F",), dims, f"{key}/{name}", P) and _check_finite(
                a, f"{key}/{name}", P):
            _check_range(a, lo, hi, f"{key}/{name}", P)


def _check_kinect(k: KinectFrames, key: str, T: int | None, K: int, P: _Problems
                  ) -> int | None:
    """Check the frames; return F (or None if frame_index is unusable)."""
    F = None
    if _check_shape(k.frame_index, ("F",), {}, f"{key}/frame_index", P):
        fi = k.frame_index
        if fi.shape[0] < 1:
            P.add(f"{key}/frame_index", "is empty, expected at least one frame")
        else:
            F = fi.shape[0]
            if (np.diff(fi) <= 0).any():
                P.add(f"{key}/frame_index", "is not strictly increasing")
            if T is not None:
                _check_range(fi, 0, T - 1, f"{key}/frame_index", P, "sample indices")
    dims = {} if F is None else {"F": F}
    if _check_shape(k.camera_pose, ("F", 7), dims, f"{key}/camera_pose", P) and _check_finite(
            k.camera_pose, f"{key}/camera_pose", P):
        _check_unit(k.camera_pose[:, 3:], f"{key}/camera_pose", "quaternions (columns 3:7)", P)
    if _check_shape(k.table_plane, ("F", 4), dims, f"{key}/table_plane", P) and _check_finite(
            k.table_plane, f"{key}/table_plane", P):
        _check_unit(k.table_plane[:, :3], f"{key}/table_plane", "plane normals (columns 0:3)",
                    P)
    if _check_shape(k.cloud_points, ("S", 3), {}, f"{key}/cloud_points", P):
        _check_finite(k.cloud_points, f"{key}/cloud_points", P)
        dims["S"] = k.cloud_points.shape[0]
    if _check_shape(k.cloud_frame, ("S",), dims, f"{key}/cloud_frame", P) and F is not None:
        _check_range(k.cloud_frame, 0, F - 1, f"{key}/cloud_frame", P, "frame numbers")
    if _check_shape(k.cloud_object, ("S",), dims, f"{key}/cloud_object", P):
        _check_range(k.cloud_object, -1, K - 1, f"{key}/cloud_object", P, "object numbers")
    return F


def _check_demo(d: Demo, key: str, skills: list[str] | None, P: _Problems) -> None:
    T = None
    if _check_shape(d.time, ("T",), {}, f"{key}/time", P):
        if d.time.shape[0] < 2:
            P.add(f"{key}/time", f"has {d.time.shape[0]} samples, expected at least 2")
        elif _check_finite(d.time, f"{key}/time", P):
            T = d.time.shape[0]
            dt = np.diff(d.time)
            if (dt <= 0).any():
                i = int(np.argmax(dt <= 0))
                P.add(f"{key}/time", f"is not strictly increasing: time[{i + 1}] = "
                                     f"{d.time[i + 1]!r} <= time[{i}] = {d.time[i]!r}")
            elif dt.max() > (1.0 + 1e-6) / MIN_RATE_HZ:
                i = int(np.argmax(dt))
                P.add(f"{key}/time", f"is sampled below {MIN_RATE_HZ:g} Hz: step {dt[i]:.6g} s "
                                     f"from index {i} to {i + 1} ({1.0 / dt[i]:.6g} Hz)")
        if T is None:
            T = d.time.shape[0]  # still check the other shapes against the time axis
    dims = {} if T is None else {"T": T}
    for name, ncol in (("joint_pos", N_JOINTS), ("hand_pos", 3), ("hand_quat", 4)):
        a = getattr(d, name)
        if (_check_shape(a, ("T", ncol), dims, f"{key}/{name}", P)
                and _check_finite(a, f"{key}/{name}", P) and name == "hand_quat"):
            _check_unit(a, f"{key}/{name}", "quaternions", P)
    if d.objects is not None:
        if not d.objects:
            P.add(f"{key}/objects", "is empty, expected at least 'o1'")
        nums = sorted(int(k[1:]) for k in d.objects)
        if nums and nums != list(range(1, len(nums) + 1)):
            P.add(f"{key}/objects", f"has keys {sorted(d.objects)}, expected o1 .. o{len(nums)}")
        for name, o in d.objects.items():
            if o is not None:
                _check_object(o, f"{key}/objects/{name}", T, P)
        F = None
        if d.kinect is not None:
            F = _check_kinect(d.kinect, f"{key}/kinect", T, len(d.objects), P)
        for name, o in sorted(d.objects.items()):
            if o is None:
                continue
            okey = f"{key}/objects/{name}/perceived"
            if o.perceived is None and d.kinect is not None:
                P.add(okey, "is missing (the demo has head-Kinect frames: every object needs "
                            "its perceived model and poses)")
            elif o.perceived is not None and d.kinect is None:
                P.add(okey, f"is given, but {key}/kinect (the frames it was perceived in) "
                            "is missing")
            elif o.perceived is not None:
                n_parts = None if o.part_names is None else len(o.part_names)
                _check_perceived(o.perceived, okey, T, F, n_parts, P)
    if d.segments is not None and skills is not None:
        skey = f"{key} attribute 'segments'"
        extra = [s for s in d.segments if s not in skills]
        missing = [s for s in skills if s not in d.segments]
        if extra:
            P.add(skey, f"names skills {extra} that are not in the task's skills {skills}")
        if missing:
            P.add(skey, f"lacks skills {missing}")
        prev = None
        for s in skills:
            if s not in d.segments:
                continue
            a, b = d.segments[s]
            if a > b or a < 0 or (T is not None and b > T - 1):
                rng = f"0 .. {T - 1}" if T is not None else "0 .. T - 1"
                P.add(skey, f"segment {s!r} = ({a}, {b}) is out of range "
                            f"(need start <= end within {rng})")
            elif prev is not None and (a < prev[1][0] or b < prev[1][1]):
                P.add(skey, f"segment {s!r} = ({a}, {b}) comes before segment {prev[0]!r} = "
                            f"{prev[1]}; segments must follow the skill order")
            prev = (s, (a, b))


def _check_relevance(rel: Any, skills: list[str] | None, objects: set[str] | None,
                     P: _Problems) -> None:
    key = "data attribute 'relevance'"
    if rel is None:
        P.add(key, "is missing")
        return
    if not isinstance(rel, dict):
        P.add(key, f"is {type(rel).__name__}, expected a dict skill -> component -> terms")
        return
    for skill, comps in rel.items():
        k1 = f"{key}[{skill!r}]"
        if skills is not None and skill not in skills:
            P.add(k1, f"names a skill that is not in the task's skills {skills}")
        if not isinstance(comps, dict):
            P.add(k1, f"is {type(comps).__name__}, expected a dict component -> terms")
            continue
        for comp, terms in comps.items():
            k2 = f"{k1}[{comp!r}]"
            if comp not in COMPONENTS:
                P.add(k2, f"names component {comp!r}, expected one of {COMPONENTS}")
            if not isinstance(terms, list):
                P.add(k2, f"is {type(terms).__name__}, expected a list of terms")
                continue
            for i, t in enumerate(terms):
                k3 = f"{k2}[{i}]"
                if not isinstance(t, dict):
                    P.add(k3, f"is {t!r}, expected a dict")
                    continue
                miss = [f for f in ("object", "part", "kind", "axis", "coef") if f not in t]
                if miss:
                    P.add(k3, f"lacks {miss}")
                if "object" in t and (not isinstance(t["object"], str) or (
                        objects is not None and t["object"] not in objects)):
                    P.add(k3, f"names object {t['object']!r}, not one of {sorted(objects or [])}")
                if "part" in t and (not isinstance(t["part"], str) or not t["part"]):
                    P.add(k3, f"has part {t['part']!r}, expected a non-empty string")
                if "kind" in t and t["kind"] not in KINDS:
                    P.add(k3, f"has kind {t['kind']!r}, expected one of {KINDS}")
                if "axis" in t and t["axis"] not in COMPONENTS:
                    P.add(k3, f"has axis {t['axis']!r}, expected one of {COMPONENTS}")
                if "coef" in t and (isinstance(t["coef"], bool)
                                    or not isinstance(t["coef"], int | float)
                                    or not math.isfinite(t["coef"])):
                    P.add(k3, f"has coef {t['coef']!r}, expected a finite number")


def _check_task(data: TaskData, P: _Problems) -> None:
    if data.demos is not None:
        if not data.demos:
            P.add("data", "holds no demos")
        keys = None
        for i, d in enumerate(data.demos):
            if d is None:
                continue
            _check_demo(d, f"data/demo_{i}", data.skills, P)
            if d.objects is not None:
                if keys is None:
                    keys = set(d.objects)
                elif set(d.objects) != keys:
                    P.add(f"data/demo_{i}/objects", f"has objects {sorted(d.objects)}, but "
                                                    f"the first demo has {sorted(keys)}")
        has = [d.kinect is not None for d in data.demos if d is not None]
        if any(has) and not all(has):
            P.add("data", f"demos {[i for i, h in enumerate(has) if not h]} lack head-Kinect "
                          "frames (kinect) that the others have: all demos or none")
        objects = keys
    else:
        objects = None
    _check_relevance(data.relevance, data.skills, objects, P)


# --------------------------------------------------------------------------------------------
# writing


def package_versions() -> dict[str, str]:
    """Versions of the packages that matter for reproducing a dataset (those installed)."""
    out = {}
    for pkg in _PACKAGES:
        with suppress(importlib.metadata.PackageNotFoundError):
            out[pkg] = importlib.metadata.version(pkg)
    out["hdf5"] = h5py.version.hdf5_version
    out["python"] = platform.python_version()
    return out


def _json(x: Any) -> str:
    return json.dumps(x, allow_nan=False, ensure_ascii=False)


def _put(g: h5py.Group, key: str, a: np.ndarray) -> None:
    kw: dict[str, Any] = {"track_times": False, "fletcher32": True}
    if a.size >= COMPRESS_MIN_SIZE:
        kw.update(chunks=True, compression="gzip", compression_opts=4, shuffle=True)
    elif a.size == 0:  # a chunk may not exceed a fixed shape: an empty array is resizable
        kw.update(chunks=tuple(max(1, n) for n in a.shape), maxshape=(None,) * a.ndim)
    else:  # one chunk: fletcher32 needs a chunked layout
        kw.update(chunks=a.shape)
    g.create_dataset(key, data=a, **kw)


def _attr_text(v: Any) -> str:
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    if isinstance(v, np.ndarray):
        return repr(v.tolist())
    if isinstance(v, np.generic):
        return repr(v.item())
    return repr(v)


def _checksum(f: h5py.File) -> str:
    """SHA-256 of every attribute (but ``checksum``) and every dataset's name, dtype, shape and
    fletcher32 flag, in name order."""
    found: list[tuple[str, Any]] = []
    f.visititems(lambda name, obj: found.append((name, obj)))
    h = hashlib.sha256()
    for name, obj in [("", f), *sorted(found, key=lambda t: t[0])]:
        if isinstance(obj, h5py.Dataset):
            h.update(f"D\0{name}\0{obj.dtype.str}\0{obj.shape}\0{obj.fletcher32}\0".encode())
        else:
            h.update(f"G\0{name}\0".encode())
        for key in sorted(obj.attrs):
            if name == "data" and key == CHECKSUM_ATTR:
                continue
            v = obj.attrs[key]
            h.update(f"A\0{key}\0{type(v).__name__}\0{_attr_text(v)}\0".encode())
    return h.hexdigest()


def _integrity(f: h5py.File, version: int) -> list[tuple[str, str]]:
    """(key, message) for every integrity problem of an open file."""
    out = []
    try:
        unchecked: list[str] = []
        f.visititems(lambda name, obj: unchecked.append(name) if isinstance(
            obj, h5py.Dataset) and not obj.fletcher32 else None)
        for name in sorted(unchecked):
            out.append((name, f"is stored without its fletcher32 checksum (format version "
                              f"{version} stores every array with one)"))
        stored = f["data"].attrs.get(CHECKSUM_ATTR)
        if isinstance(stored, bytes):
            stored = stored.decode("utf-8", "replace")
        if stored is None:
            out.append((f"data attribute {CHECKSUM_ATTR!r}", "is missing"))
        elif stored != _checksum(f):
            out.append((f"data attribute {CHECKSUM_ATTR!r}",
                        "does not match the file's attributes and array headers (a flipped bit, "
                        "or an edit outside write_task)"))
    except (OSError, RuntimeError, KeyError) as e:
        out.append(("", f"cannot be verified (file truncated or corrupt?): {e}"))
    return out


def _write_demo(g: h5py.Group, d: Demo) -> None:
    g.attrs["num_samples"] = np.int64(d.time.shape[0])
    g.attrs["segments"] = _json({k: list(v) for k, v in d.segments.items()})
    g.attrs["object_set"] = np.int64(d.object_set)
    g.attrs["arm"] = d.arm
    g.attrs["seed"] = np.int64(d.seed)
    g.attrs["joint_names"] = _json(d.joint_names)
    for key in ("time", "joint_pos", "hand_pos", "hand_quat"):
        _put(g, key, getattr(d, key))
    og = g.create_group("objects")
    for name in sorted(d.objects, key=lambda k: int(k[1:])):
        o = d.objects[name]
        h = og.create_group(name)
        h.attrs["name"] = o.name
        h.attrs["role"] = o.role
        h.attrs["part_names"] = _json(o.part_names)
        for key in ("pose", "points", "normals", "gt_part"):
            _put(h, key, getattr(o, key))
        if o.perceived is not None:
            pg = h.create_group("perceived")
            for key in _PERCEIVED_FLOAT + _PERCEIVED_INT:
                _put(pg, key, getattr(o.perceived, key))
    if d.kinect is not None:
        kg = g.create_group("kinect")
        kg.attrs["settings"] = _json(d.kinect.settings)
        for key in _KINECT_FLOAT + _KINECT_INT:
            _put(kg, key, getattr(d.kinect, key))


def _write_file(f: h5py.File, data: TaskData) -> None:
    g = f.create_group("data")
    g.attrs["format"] = FORMAT
    g.attrs["format_version"] = np.int64(FORMAT_VERSION)
    g.attrs["task"] = data.task
    g.attrs["skills"] = _json(data.skills)
    g.attrs["relevance"] = _json(data.relevance)
    g.attrs["seed"] = np.int64(data.seed)
    g.attrs["attrs"] = _json(data.attrs)
    g.attrs["package_versions"] = _json(package_versions())
    g.attrs["num_demos"] = np.int64(len(data.demos))
    g.attrs["total"] = np.int64(sum(d.time.shape[0] for d in data.demos))
    for i, d in enumerate(data.demos):
        _write_demo(g.create_group(f"demo_{i}"), d)
    g.attrs[CHECKSUM_ATTR] = _checksum(f)


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return  # e.g. Windows: directories cannot be opened
    try:
        with suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


def write_task(path: str | os.PathLike, data: TaskData) -> Path:
    """Validate ``data`` and write it atomically to ``path`` (see the module docstring)."""
    path = Path(path)
    P = _Problems(os.fspath(path))
    canon = _coerce_task(data, P)
    if canon is not None:
        _check_task(canon, P)
    if P.items:
        raise P.error()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        with h5py.File(tmp, "x") as f:
            _write_file(f, canon)
        problems = validate(tmp)
        if problems:  # a bug of this module, not of the caller's data
            raise DatasetError(f"{path}: the file written does not read back: {problems}")
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)
    return path


# --------------------------------------------------------------------------------------------
# reading


def _has_signature(path: Path, size: int) -> bool:
    """Whether the HDF5 signature sits at offset 0, 512, 1024, ... (user-block sizes)."""
    with open(path, "rb") as fh:
        off = 0
        while off + len(_HDF5_SIGNATURE) <= size:
            fh.seek(off)
            if fh.read(len(_HDF5_SIGNATURE)) == _HDF5_SIGNATURE:
                return True
            off = 512 if off == 0 else off * 2
    return False


def _attr(g: h5py.Group, name: str, kind: str, key: str, P: _Problems) -> Any:
    """Read attribute ``name`` of ``g`` as ``kind`` ("str", "int" or "json"); None if bad."""
    where = f"{key} attribute {name!r}"
    try:
        if name not in g.attrs:
            P.add(where, "is missing")
            return None
        v = g.attrs[name]
    except (OSError, RuntimeError, KeyError) as e:
        P.add(where, f"cannot be read (file truncated or corrupt?): {e}")
        return None
    if isinstance(v, bytes):
        v = v.decode("utf-8", "replace")
    if kind == "int":
        if isinstance(v, np.ndarray) or not _is_int(v):
            P.add(where, f"is {v!r}, expected an integer")
            return None
        return int(v)
    if not isinstance(v, str):
        P.add(where, f"is {v!r}, expected a string")
        return None
    if kind == "json":
        try:
            return json.loads(v)
        except ValueError as e:
            P.add(where, f"is not valid JSON: {e}")
            return None
    return v


def _dataset(g: h5py.Group, name: str, kind: str, key: str, P: _Problems) -> np.ndarray | None:
    where = f"{key}/{name}"
    try:
        if name not in g:
            P.add(where, "is missing")
            return None
        ds = g[name]
        if not isinstance(ds, h5py.Dataset):
            P.add(where, "is not a dataset")
            return None
        want = np.dtype(np.float64 if kind == "f" else np.int64)
        if ds.dtype.kind != kind or ds.dtype.itemsize != 8:
            P.add(where, f"has dtype {ds.dtype}, expected {want}")
            return None
        try:
            a = ds[()]
        except OSError as e:
            if ds.fletcher32 and "filter" in str(e):
                raise OSError(f"its data fail their fletcher32 checksum (a flipped bit?): "
                              f"{e}") from e
            raise
    except (OSError, RuntimeError, KeyError, ValueError) as e:
        P.add(where, f"cannot be read (file truncated or corrupt?): {e}")
        return None
    return np.ascontiguousarray(np.asarray(a).astype(want, copy=False))


def _members(g: h5py.Group, pattern: re.Pattern, what: str, prefix: str, key: str,
             P: _Problems, first: int) -> list[str]:
    """Names of ``g`` matching ``pattern`` sorted by number; reports others and gaps."""
    try:
        names = list(g.keys())
    except (OSError, RuntimeError) as e:
        P.add(key, f"cannot be listed (file truncated or corrupt?): {e}")
        return []
    nums = {}
    for n in names:
        m = pattern.fullmatch(n)
        if m:
            nums[int(m.group(1))] = n
        else:
            P.add(f"{key}/{n}", f"is not expected here (expected {prefix}{first}, "
                                f"{prefix}{first + 1}, ...)")
    want = list(range(first, first + len(nums)))
    if sorted(nums) != want:
        P.add(key, f"has {what} numbered {sorted(nums)}, expected {want}")
    return [nums[i] for i in sorted(nums)]


def _optional_group(g: h5py.Group, name: str, read: Callable[[h5py.Group, str, _Problems], Any],
                    key: str, P: _Problems) -> Any:
    """``read(g[name], f"{key}/{name}", P)`` where ``g`` has a group ``name``; None where it has
    nothing by that name, or (a problem noted) something that is not a group."""
    if name not in g:
        return None
    if not isinstance(g[name], h5py.Group):
        P.add(f"{key}/{name}", "is not a group")
        return None
    return read(g[name], f"{key}/{name}", P)


def _read_perceived(g: h5py.Group, key: str, P: _Problems) -> PerceivedObject:
    kw = {f: _dataset(g, f, "f", key, P) for f in _PERCEIVED_FLOAT}
    kw |= {f: _dataset(g, f, "i", key, P) for f in _PERCEIVED_INT}
    return PerceivedObject(**kw)


def _read_kinect(g: h5py.Group, key: str, P: _Problems) -> KinectFrames:
    kw = {f: _dataset(g, f, "f", key, P) for f in _KINECT_FLOAT}
    kw |= {f: _dataset(g, f, "i", key, P) for f in _KINECT_INT}
    settings = _attr(g, "settings", "json", key, P)
    if settings is not None and not isinstance(settings, dict):
        P.add(f"{key} attribute 'settings'", f"is {type(settings).__name__}, expected a JSON "
                                             "object")
        settings = None
    return KinectFrames(**kw, settings=settings or {})


def _read_object(g: h5py.Group, key: str, P: _Problems) -> ObjectTrack:
    pn = _attr(g, "part_names", "json", key, P)
    perceived = _optional_group(g, "perceived", _read_perceived, key, P)
    return ObjectTrack(
        name=_attr(g, "name", "str", key, P),
        role=_attr(g, "role", "str", key, P),
        pose=_dataset(g, "pose", "f", key, P),
        points=_dataset(g, "points", "f", key, P),
        normals=_dataset(g, "normals", "f", key, P),
        gt_part=_dataset(g, "gt_part", "i", key, P),
        part_names=None if pn is None else _check_str_list(pn, f"{key} attribute 'part_names'",
                                                           P),
        perceived=perceived,
    )


def _read_demo(g: h5py.Group, key: str, P: _Problems) -> Demo:
    objects = None
    if "objects" not in g or not isinstance(g["objects"], h5py.Group):
        P.add(f"{key}/objects", "is missing (expected a group)")
    else:
        og = g["objects"]
        objects = {}
        for name in _members(og, _OBJ_RE, "objects", "o", f"{key}/objects", P, 1):
            if isinstance(og[name], h5py.Group):
                objects[name] = _read_object(og[name], f"{key}/objects/{name}", P)
            else:
                P.add(f"{key}/objects/{name}", "is not a group")
    jn = _attr(g, "joint_names", "json", key, P)
    segs = _attr(g, "segments", "json", key, P)
    kinect = _optional_group(g, "kinect", _read_kinect, key, P)
    d = Demo(
        time=_dataset(g, "time", "f", key, P),
        joint_pos=_dataset(g, "joint_pos", "f", key, P),
        hand_pos=_dataset(g, "hand_pos", "f", key, P),
        hand_quat=_dataset(g, "hand_quat", "f", key, P),
        objects=objects,
        segments=None if segs is None else _coerce_segments(
            segs, f"{key} attribute 'segments'", P),
        object_set=_attr(g, "object_set", "int", key, P),
        arm=_attr(g, "arm", "str", key, P),
        seed=_attr(g, "seed", "int", key, P),
        joint_names=None if jn is None else _check_str_list(
            jn, f"{key} attribute 'joint_names'", P, N_JOINTS),
        kinect=kinect,
    )
    n = _attr(g, "num_samples", "int", key, P)
    if n is not None and d.time is not None and d.time.ndim == 1 and n != d.time.shape[0]:
        P.add(f"{key} attribute 'num_samples'", f"is {n}, but time has {d.time.shape[0]} samples")
    if d.arm is not None:
        d.arm = _check_str(d.arm, f"{key} attribute 'arm'", P, ARMS)
    return d


def _read_open(f: h5py.File, P: _Problems,
               integrity: list[tuple[str, str]]) -> TaskData | None:
    foreign = "is an HDF5 file but not a skillprior task file"
    if "data" not in f or not isinstance(f["data"], h5py.Group):
        P.add("", f"{foreign} (it has no group 'data'; top level: {sorted(f.keys())})")
        return None
    g = f["data"]
    fmt = g.attrs.get("format")
    if isinstance(fmt, bytes):
        fmt = fmt.decode("utf-8", "replace")
    if fmt != FORMAT:
        P.add("", f"{foreign} (data attribute 'format' is {fmt!r}, expected {FORMAT!r})")
        return None
    version = _attr(g, "format_version", "int", "data", P)
    if version is None:
        return None
    if version in OLD_VERSIONS:
        P.add("data attribute 'format_version'",
              f"is {version}: the file predates format version {FORMAT_VERSION} (the head "
              f"Kinect's frames, single-view models and tracked poses) and is no longer read; "
              f"generate it again (python -m skillprior.apps.generate)")
        return None
    if version not in READ_VERSIONS:
        P.add("data attribute 'format_version'",
              f"is {version}; this reader understands versions "
              f"{', '.join(map(str, READ_VERSIONS))}")
        return None
    integrity.extend(_integrity(f, version))
    demos = []
    for name in _members(g, _DEMO_RE, "demos", "demo_", "data", P, 0):
        if isinstance(g[name], h5py.Group):
            demos.append(_read_demo(g[name], f"data/{name}", P))
        else:
            P.add(f"data/{name}", "is not a group")
    n = _attr(g, "num_demos", "int", "data", P)
    if n is not None and n != len(demos):
        P.add("data attribute 'num_demos'", f"is {n}, but the file holds {len(demos)} demos")
    skills = _attr(g, "skills", "json", "data", P)
    attrs = _attr(g, "attrs", "json", "data", P)
    if attrs is not None and not isinstance(attrs, dict):
        P.add("data attribute 'attrs'", f"is {type(attrs).__name__}, expected a JSON object")
        attrs = None
    versions = _attr(g, "package_versions", "json", "data", P)
    attrs = dict(attrs or {})
    attrs["package_versions"] = versions
    return TaskData(
        task=_attr(g, "task", "str", "data", P),
        skills=None if skills is None else _check_str_list(
            skills, "data attribute 'skills'", P),
        demos=demos,
        relevance=_attr(g, "relevance", "json", "data", P),
        seed=_attr(g, "seed", "int", "data", P),
        attrs=attrs,
    )


def _read(path: str | os.PathLike) -> tuple[TaskData | None, _Problems]:
    p = Path(path)
    P = _Problems(os.fspath(path))
    if not p.exists():
        P.add("", "no such file")
        return None, P
    if not p.is_file():
        P.add("", "is not a regular file")
        return None, P
    size = p.stat().st_size
    if size == 0:
        P.add("", "is empty (0 bytes), not an HDF5 file")
        return None, P
    try:
        f = h5py.File(p, "r")
    except OSError as e:
        if e.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES) and (
                "lock" in str(e).lower()):
            raise DatasetLockedError(
                e.errno, f"{path}: is locked: another process holds it open for writing (HDF5 "
                         f"file locking), so it was not read or checked; retry once the writer "
                         f"has closed it ({e})") from e
        if _has_signature(p, size):
            P.add("", f"is a truncated or corrupt HDF5 file ({size} bytes) and cannot be "
                      f"opened: {e}")
        else:
            P.add("", f"is not an HDF5 file (no HDF5 signature in its {size} bytes)")
        return None, P
    integrity: list[tuple[str, str]] = []
    try:
        with f:
            data = _read_open(f, P, integrity)
    except (OSError, RuntimeError, KeyError) as e:
        P.add("", f"cannot be read (file truncated or corrupt?): {e}")
        return None, P
    if data is not None:
        _check_task(data, P)
    if not P.items:  # the values pass: now whether they are the ones written
        for key, msg in integrity:
            P.add(key, msg)
    return data, P


def validate(path: str | os.PathLike) -> list[str]:
    """The problems of the dataset file at ``path``; an empty list if it is fine.

    Raises :class:`DatasetLockedError` (and nothing else for a bad file) if a writer holds it.
    """
    return _read(path)[1].items


def read_task(path: str | os.PathLike) -> TaskData:
    """Read and validate the dataset file at ``path``; raise `DatasetError` on any problem
    (:class:`DatasetLockedError` if a writer holds it open)."""
    data, P = _read(path)
    if P.items or data is None:
        raise P.error()
    return data

"""The values a task's demonstrations must hold, checked on writing and on reading.

Values checked (on write and on read)
-------------------------------------
* every array finite (no NaN/inf), of the shape above; T >= 2, P >= 1;
* ``time`` strictly increasing with every step <= 1/30 s (>= 30 Hz, relative slack 1e-6; the
  importers, :mod:`skillprior.data.arrays`, resample slower recordings onto a 30 Hz grid);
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
* ``joint_pos`` (T, J) with ``joint_names`` J unique strings, any J >= 0 (the robot's own
  joints; the simulated PR2 records 8, an imported demo may record none);
* ``arm`` "right" or "left"; seeds and ``object_set`` integers
  in int64's range; ``task``, object ``name`` and ``role`` non-empty strings (``role`` is free
  text: the demonstrator uses "grasped", "target", "distractor", "tool", "support").
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from skillprior.data.demonstration import (
    DatasetError,
    Demo,
    KinectFrames,
    ObjectTrack,
    PerceivedObject,
    TaskData,
)
from skillprior.names import COMPONENTS, KINDS

KINDS_OF_MODEL_POINT = (0, 1, 2, 3)  # seen, side, bottom, stand-in (not segmented)
MIN_RATE_HZ = 30.0
UNIT_TOL = 1e-5
ARMS = ("right", "left")
OBJECT_KEY = re.compile(r"o([1-9][0-9]*)")  # an object's key: o1, o2, ...
_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1

# --------------------------------------------------------------------------------------------
# problems


class Problems:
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


def _float_array(x: Any, key: str, P: Problems) -> np.ndarray | None:
    if x is None:
        P.add(key, "is missing")
        return None
    a = np.asarray(x)
    if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
        P.add(key, f"has dtype {a.dtype}, expected float64")
        return None
    return np.ascontiguousarray(a, dtype=np.float64)


def _int_array(x: Any, key: str, P: Problems) -> np.ndarray | None:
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


def is_int(x: Any) -> bool:
    return isinstance(x, int | np.integer) and not isinstance(x, bool | np.bool_)


def _check_int(x: Any, key: str, P: Problems) -> int | None:
    if x is None:
        P.add(key, "is missing")
        return None
    if not is_int(x):
        P.add(key, f"is {x!r} ({type(x).__name__}), expected an integer")
        return None
    v = int(x)
    if not _INT64_MIN <= v <= _INT64_MAX:
        P.add(key, f"is {v}, beyond int64's range")
        return None
    return v


def check_str(x: Any, key: str, P: Problems, choices: tuple[str, ...] = ()) -> str | None:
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


def check_str_list(x: Any, key: str, P: Problems, n: int | None = None) -> list[str] | None:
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


def _jsonable(x: Any, key: str, P: Problems) -> Any:
    """Normalise ``x`` to strict JSON values (tuples -> lists, numpy -> Python); report others."""
    if x is None or isinstance(x, bool | str):
        return x
    if isinstance(x, np.bool_):
        return bool(x)
    if is_int(x):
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
                 P: Problems) -> bool:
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


def _check_finite(a: np.ndarray, key: str, P: Problems) -> bool:
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        P.add(key, f"has {int(bad.sum())} non-finite values "
                   f"(first {float(a[idx])!r} at index {idx})")
        return False
    return True


def _check_unit(a: np.ndarray, key: str, what: str, P: Problems) -> None:
    err = np.abs(np.linalg.norm(a, axis=-1) - 1.0)
    bad = err > UNIT_TOL
    if bad.any():
        i = int(np.argmax(bad))
        P.add(key, f"has {int(bad.sum())} {what} that are not unit (first at row {i}, "
                   f"norm {np.linalg.norm(a[i]):.6g})")


def _coerce_object(o: Any, key: str, P: Problems) -> ObjectTrack | None:
    if not isinstance(o, ObjectTrack):
        P.add(key, f"is {type(o).__name__}, expected ObjectTrack")
        return None
    return ObjectTrack(
        name=check_str(o.name, f"{key} attribute 'name'", P),
        role=check_str(o.role, f"{key} attribute 'role'", P),
        pose=_float_array(o.pose, f"{key}/pose", P),
        points=_float_array(o.points, f"{key}/points", P),
        normals=_float_array(o.normals, f"{key}/normals", P),
        gt_part=_int_array(o.gt_part, f"{key}/gt_part", P),
        part_names=check_str_list(o.part_names, f"{key} attribute 'part_names'", P),
        perceived=None if o.perceived is None else _coerce_perceived(
            o.perceived, f"{key}/perceived", P),
    )


PERCEIVED_FLOAT = ("model_points", "model_normals", "pose", "frame_pose", "fitness", "iou")
PERCEIVED_INT = ("model_gt_part", "model_kind", "lost", "visible")
KINECT_FLOAT = ("camera_pose", "table_plane", "cloud_points")
KINECT_INT = ("frame_index", "cloud_frame", "cloud_object")


def _coerced_arrays(obj: Any, cls: type, floats: tuple[str, ...], ints: tuple[str, ...],
                    key: str, P: Problems) -> dict[str, np.ndarray] | None:
    """``obj``'s float and int array fields, coerced (problems added to ``P``), or None (and a
    problem) when ``obj`` is not a ``cls``."""
    if not isinstance(obj, cls):
        P.add(key, f"is {type(obj).__name__}, expected {cls.__name__}")
        return None
    kw = {f: _float_array(getattr(obj, f), f"{key}/{f}", P) for f in floats}
    return kw | {f: _int_array(getattr(obj, f), f"{key}/{f}", P) for f in ints}


def _coerce_perceived(o: Any, key: str, P: Problems) -> PerceivedObject | None:
    kw = _coerced_arrays(o, PerceivedObject, PERCEIVED_FLOAT, PERCEIVED_INT, key, P)
    return None if kw is None else PerceivedObject(**kw)


def _coerce_kinect(k: Any, key: str, P: Problems) -> KinectFrames | None:
    kw = _coerced_arrays(k, KinectFrames, KINECT_FLOAT, KINECT_INT, key, P)
    if kw is None:
        return None
    settings = k.settings if k.settings is not None else {}
    if not isinstance(settings, dict):
        P.add(f"{key} attribute 'settings'", f"is {type(settings).__name__}, expected a dict")
        settings = {}
    return KinectFrames(**kw, settings=_jsonable(settings, f"{key} attribute 'settings'", P))


def coerce_segments(segs: Any, key: str, P: Problems) -> dict[str, tuple[int, int]] | None:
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
                or not all(is_int(v) for v in se)):
            P.add(key, f"entry {name!r}: {se!r} is not a pair of integers (start, end)")
            continue
        out[name] = (int(se[0]), int(se[1]))
    return out


def _coerce_demo(d: Any, key: str, P: Problems) -> Demo | None:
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
            if not isinstance(name, str) or not OBJECT_KEY.fullmatch(name):
                P.add(f"{key}/objects", f"has key {name!r}, expected 'o1', 'o2', ...")
                continue
            objects[name] = _coerce_object(o, f"{key}/objects/{name}", P)
    return Demo(
        time=_float_array(d.time, f"{key}/time", P),
        joint_pos=_float_array(d.joint_pos, f"{key}/joint_pos", P),
        hand_pos=_float_array(d.hand_pos, f"{key}/hand_pos", P),
        hand_quat=_float_array(d.hand_quat, f"{key}/hand_quat", P),
        objects=objects,
        segments=coerce_segments(d.segments, f"{key} attribute 'segments'", P),
        object_set=_check_int(d.object_set, f"{key} attribute 'object_set'", P),
        arm=check_str(d.arm, f"{key} attribute 'arm'", P, ARMS),
        seed=_check_int(d.seed, f"{key} attribute 'seed'", P),
        joint_names=check_str_list(d.joint_names, f"{key} attribute 'joint_names'", P),
        kinect=None if d.kinect is None else _coerce_kinect(d.kinect, f"{key}/kinect", P),
    )


def coerce_task(data: Any, P: Problems) -> TaskData | None:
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
        task=check_str(data.task, "data attribute 'task'", P),
        skills=check_str_list(data.skills, "data attribute 'skills'", P),
        demos=demos,
        relevance=_jsonable(data.relevance, "data attribute 'relevance'", P),
        seed=_check_int(data.seed, "data attribute 'seed'", P),
        attrs=_jsonable(attrs, "data attribute 'attrs'", P),
    )


def _check_object(o: ObjectTrack, key: str, T: int | None, P: Problems) -> None:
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


def _check_range(a: np.ndarray, lo: float, hi: float, key: str, P: Problems,
                 what: str = "values") -> None:
    bad = (a < lo) | (a > hi)
    if bad.any():
        i = np.unravel_index(int(np.argmax(bad)), a.shape)
        P.add(key, f"has {int(bad.sum())} {what} outside [{lo:g}, {hi:g}] (first "
                   f"{a[i].item()!r} at index {tuple(int(j) for j in i)})")


def _check_perceived(o: PerceivedObject, key: str, T: int | None, F: int | None,
                     n_parts: int | None, P: Problems) -> None:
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


def _check_kinect(k: KinectFrames, key: str, T: int | None, K: int, P: Problems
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


def _check_demo(d: Demo, key: str, skills: list[str] | None, P: Problems) -> None:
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
                                     f"from index {i} to {i + 1} ({1.0 / dt[i]:.6g} Hz); "
                                     "skillprior.data.arrays resamples slower recordings")
        if T is None:
            T = d.time.shape[0]  # still check the other shapes against the time axis
    dims = {} if T is None else {"T": T}
    if d.joint_names is not None:
        dims["J"] = len(d.joint_names)
    for name, ncol in (("joint_pos", "J"), ("hand_pos", 3), ("hand_quat", 4)):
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
                     P: Problems) -> None:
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


def check_task(data: TaskData, P: Problems) -> None:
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

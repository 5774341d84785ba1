"""Demonstrations of any robot from plain arrays: the public way to bring your own data.

    from skillprior.data import DemoArrays, ObjectArrays, ObjectModel, task_from_arrays
    task = task_from_arrays("push_box", ["push"], [DemoArrays(...), ...], quat_order="xyzw")
    write_task("push_box.h5", task)

Units and frames, once for everything here: metres, seconds, radians; every pose (the hand's,
each object's) is the pose of that frame in the robot's base frame (the world of the data);
an object's model is in the object's own frame (the frame its pose trajectory moves).

* :class:`ObjectModel` — an object's point cloud (P, 3), optional unit normals (estimated from
  the points' 16 nearest neighbours when not given, oriented away from the cloud's centroid) and
  optional part labels (P,) into ``part_names`` (-1: none); :func:`mesh_model` samples one from a
  triangle mesh (area-weighted, the faces' normals, labels per face).
* :class:`ObjectArrays` — one object of one demo: its pose trajectory (positions (T, 3) and
  quaternions (T, 4), or one pose (3,) + (4,) for an object that does not move), its model (or
  None: the object is then its frame's origin, one point with normal +z, so its features are its
  position) and a free-text ``role``.
* :class:`DemoArrays` — one demo: time stamps (T,) at any rate, the hand's pose trajectory, the
  objects in a fixed order (they become ``o1``, ``o2``, ... in every demo), the skill segments
  ``{skill: (start, end)}`` (inclusive; in samples or in seconds, ``segment_unit``), optionally
  the robot's joints (T, J) with their J names (any robot, any J; none is fine).
* :func:`task_from_arrays` — checks every demo (a problem names the demo and the array), turns
  quaternions into the file's wxyz order (``quat_order`` says which order the arrays hold: there
  is no default), normalises them (a quaternion of norm 0 is an error), resamples a demo recorded
  below the task file's 30 Hz (below) and returns the :class:`TaskData` that
  :func:`skillprior.data.write_task` writes atomically.

Rates. The task file holds samples at least 30 Hz apart (``checks.MIN_RATE_HZ``): the DMP fit
differentiates the hand's path twice by finite differences on the time stamps (any spacing), and
part extraction subsamples the poses at 1 Hz by time, so a faster or uneven recording is kept
as it is. A demo with a step longer than 1/30 s is resampled onto the grid ``t0 + k / rate_hz`` from
its first time stamp, k = 0 … ceil(duration · rate_hz) (``rate_hz`` >= 30, default 30: exactly
that rate, so that a fixed-rate export such as LeRobot's takes the file as it is; a last sample
past the recording's end, by less than one step, holds the recording's last values):
positions and joints linearly, quaternions by spherical linear interpolation; its segments
(converted to seconds where given in samples, by the original time stamps) go to the nearest new
sample. ``TaskData.attrs["import"]`` records per resampled demo its original sample count and
mean rate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from skillprior.data.checks import MIN_RATE_HZ, Problems
from skillprior.data.demonstration import Demo, ObjectTrack, TaskData
from skillprior.point_clouds import estimate_normals

__all__ = ["QUAT_ORDERS", "SEGMENT_UNITS", "DemoArrays", "ObjectArrays", "ObjectModel",
           "mesh_model", "task_from_arrays"]

QUAT_ORDERS = ("wxyz", "xyzw")
SEGMENT_UNITS = ("samples", "seconds")
MIN_QUAT_NORM = 1e-9  # below this a quaternion is no rotation
NORMAL_NEIGHBOURS = 16


@dataclass
class ObjectModel:
    """An object's model in its own frame: points (P, 3) m, optional unit normals (P, 3),
    optional part labels (P,) int into ``part_names`` (-1: in no part)."""

    points: Any
    normals: Any = None
    labels: Any = None
    part_names: Sequence[str] = ()


@dataclass
class ObjectArrays:
    """One object of one demo: pose trajectory (T, 3) + (T, 4), or one pose (3,) + (4,) when it
    does not move, in the robot base frame; its model (None: a point at its frame's origin)."""

    name: str
    position: Any
    quat: Any
    model: ObjectModel | None = None
    role: str = "object"


@dataclass
class DemoArrays:
    """One demo: ``time`` (T,) s increasing, ``hand_pos`` (T, 3) m and ``hand_quat`` (T, 4) in
    the robot base frame, ``objects`` (o1, o2, ... in this order), ``segments`` {skill: (start,
    end)} inclusive, ``joints`` (T, J) with ``joint_names`` (J), optional."""

    time: Any
    hand_pos: Any
    hand_quat: Any
    objects: Sequence[ObjectArrays]
    segments: Mapping[str, Sequence[float]]
    joints: Any = None
    joint_names: Sequence[str] = ()
    seed: int = 0
    object_set: int = 0
    attrs: dict = field(default_factory=dict)


def mesh_model(vertices, faces, n_points: int = 2048, seed: int = 0, face_labels=None,
               part_names: Sequence[str] = ()) -> ObjectModel:
    """An :class:`ObjectModel` of ``n_points`` drawn uniformly on a triangle mesh's surface.

    ``vertices`` (V, 3) m in the object frame, ``faces`` (F, 3) vertex indices, counter-clockwise
    seen from outside (the normals are the faces', by the right-hand rule); ``face_labels`` (F,)
    int into ``part_names`` give each point its face's part. Deterministic for a ``seed``.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"mesh: vertices must be (V, 3) and faces (F, 3) with F >= 1, got "
                         f"{v.shape} and {f.shape}")
    if f.dtype.kind not in "iu" or f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"mesh: faces must index the {len(v)} vertices")
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    if not np.isfinite(area).all() or area.sum() <= 0:
        raise ValueError("mesh: its faces have no area (or non-finite vertices)")
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(f), size=n_points, p=area / area.sum())
    r1, r2 = rng.random(n_points), rng.random(n_points)
    s = np.sqrt(r1)
    points = ((1 - s)[:, None] * a[pick] + (s * (1 - r2))[:, None] * b[pick]
              + (s * r2)[:, None] * c[pick])
    keep = area[pick] > 0
    normals = cross[pick] / np.where(area[pick] > 0, 2 * area[pick], 1.0)[:, None]
    labels = None if face_labels is None else np.asarray(face_labels)[pick][keep]
    return ObjectModel(points[keep], normals[keep], labels, tuple(part_names))


# --------------------------------------------------------------------------------------------
# checks and conversions of one demo


def _array(x, key: str, ncol: int | None, P: Problems, rows: int | None = None
           ) -> np.ndarray | None:
    """``x`` as float64 of shape (rows, ncol) or (rows,); None (and a problem) if it is not."""
    if x is None:
        P.add(key, "is missing")
        return None
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        P.add(key, f"is not numeric: {e}")
        return None
    want = (rows if rows is not None else "T",) + (() if ncol is None else (ncol,))
    ok = a.ndim == len(want) and (ncol is None or a.shape[-1] == ncol) and (
        rows is None or a.shape[0] == rows)
    if not ok:
        P.add(key, f"has shape {a.shape}, expected ({', '.join(map(str, want))})")
        return None
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        P.add(key, f"has {int(bad.sum())} non-finite values (first {float(a[idx])!r} at "
                   f"index {idx})")
        return None
    return a


def _wxyz(q: np.ndarray | None, order: str, key: str, P: Problems) -> np.ndarray | None:
    """Unit wxyz quaternions from ``q`` (..., 4) in ``order``; a zero one is a problem."""
    if q is None:
        return None
    n = np.linalg.norm(q, axis=-1)
    bad = n < MIN_QUAT_NORM
    if bad.any():
        i = int(np.argmax(bad.reshape(-1)))
        P.add(key, f"has {int(bad.sum())} quaternions of norm 0 (first at row {i}), which are "
                   "no rotation")
        return None
    q = q / n[..., None]
    return q if order == "wxyz" else np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def _model_track(model: ObjectModel | None, key: str, P: Problems
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]] | None:
    """(points, normals, gt_part, part_names) of an object's model (module docstring)."""
    if model is None:
        return np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]), np.full(1, -1, np.int64), []
    if not isinstance(model, ObjectModel):
        P.add(key, f"is {type(model).__name__}, expected ObjectModel or None")
        return None
    points = _array(model.points, f"{key} points", 3, P)
    if points is None:
        return None
    n = len(points)
    if n < 3 and model.normals is None:
        P.add(f"{key} points", f"has {n} points: give their normals, or at least 3 points")
        return None
    if model.normals is None:
        normals = estimate_normals(points, k=NORMAL_NEIGHBOURS,
                                   reference=points - points.mean(axis=0))
    else:
        normals = _array(model.normals, f"{key} normals", 3, P, rows=n)
        if normals is None:
            return None
        norm = np.linalg.norm(normals, axis=1)
        if (norm < MIN_QUAT_NORM).any():
            P.add(f"{key} normals", f"has {int((norm < MIN_QUAT_NORM).sum())} normals of "
                                    "length 0")
            return None
        normals = normals / norm[:, None]
    names = list(model.part_names)
    if model.labels is None:
        labels = np.full(n, -1, np.int64)
    else:
        labels = np.asarray(model.labels)
        if labels.shape != (n,) or labels.dtype.kind not in "iu":
            P.add(f"{key} labels", f"has shape {labels.shape} and dtype {labels.dtype}, "
                                   f"expected ({n},) integers")
            return None
        labels = labels.astype(np.int64)
        if labels.size and (labels.min() < -1 or labels.max() >= len(names)):
            P.add(f"{key} labels", f"holds labels in [{labels.min()}, {labels.max()}], outside "
                                   f"[-1, {len(names)}) for part_names {names}")
            return None
    return points, normals, labels, names


def _segments(segments: Any, time: np.ndarray, skills: Sequence[str], unit: str, key: str,
              P: Problems) -> dict[str, tuple[float, float]] | None:
    """Segments as (start, end) times in seconds, checked to lie within the demo."""
    if not isinstance(segments, Mapping):
        P.add(key, f"is {type(segments).__name__}, expected a dict skill -> (start, end)")
        return None
    missing = [s for s in skills if s not in segments]
    extra = [s for s in segments if s not in skills]
    if missing or extra:
        P.add(key, f"names skills {list(segments)}, expected the task's skills {list(skills)}")
        return None
    T, out = len(time), {}
    for s in skills:
        se = segments[s]
        if isinstance(se, str | bytes) or not isinstance(se, Sequence | np.ndarray) or \
                len(se) != 2:
            P.add(key, f"segment {s!r} is {se!r}, expected (start, end)")
            return None
        a, b = se
        if unit == "samples":
            if not all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in se):
                P.add(key, f"segment {s!r} = {tuple(se)} is not a pair of sample indices")
                return None
            if not 0 <= a <= b:
                P.add(key, f"segment {s!r} = ({a}, {b}) samples: need 0 <= start <= end")
                return None
            if b > T - 1:
                P.add(key, f"segment {s!r} = ({a}, {b}) samples ends after the demo's last "
                           f"sample {T - 1} (the demo has {T} samples)")
                return None
            out[s] = (float(time[a]), float(time[b]))
        else:
            if not all(isinstance(v, int | float | np.number) and math.isfinite(v)
                       for v in se) or a > b:
                P.add(key, f"segment {s!r} = {tuple(se)} s: need finite start <= end")
                return None
            slack = 1e-9 * max(1.0, abs(time[-1]))
            if a < time[0] - slack or b > time[-1] + slack:
                P.add(key, f"segment {s!r} = ({a:g}, {b:g}) s lies outside the demo's time "
                           f"stamps {time[0]:g} .. {time[-1]:g} s")
                return None
            out[s] = (float(a), float(b))
    return out


def _resample(time: np.ndarray, rate_hz: float) -> np.ndarray:
    """The grid ``t0 + k / rate_hz``, k = 0 … ceil(duration · rate_hz): exactly ``rate_hz``,
    its last sample at or up to one step past the recording's last."""
    n = max(1, math.ceil((time[-1] - time[0]) * rate_hz - 1e-9))
    return time[0] + np.arange(n + 1) / float(rate_hz)


def _interp(t_new: np.ndarray, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t_new, t, y[:, j]) for j in range(y.shape[1])], axis=1) \
        if y.shape[1] else np.zeros((len(t_new), 0))


def _slerp(t_new: np.ndarray, t: np.ndarray, wxyz: np.ndarray) -> np.ndarray:
    xyzw = np.concatenate([wxyz[:, 1:], wxyz[:, :1]], axis=1)
    q = Slerp(t, Rotation.from_quat(xyzw))(t_new).as_quat()
    return np.concatenate([q[:, 3:], q[:, :3]], axis=1)


def _nearest(time: np.ndarray, t: float) -> int:
    i = int(np.clip(np.searchsorted(time, t), 1, len(time) - 1))
    return i - 1 if t - time[i - 1] <= time[i] - t else i


def _demo(d: DemoArrays, i: int, skills: Sequence[str], quat_order: str, unit: str,
          rate_hz: float, arm: str, P: Problems) -> tuple[Demo | None, dict | None]:
    """One :class:`Demo` (None where it has problems) and what resampling did (or None)."""
    key = f"demo {i}"
    if not isinstance(d, DemoArrays):
        P.add(key, f"is {type(d).__name__}, expected DemoArrays")
        return None, None
    n0 = len(P.items)
    time = _array(d.time, f"{key} time", None, P)
    if time is not None:
        if len(time) < 2:
            P.add(f"{key} time", f"has {len(time)} samples, expected at least 2")
            time = None
        elif (np.diff(time) <= 0).any():
            j = int(np.argmax(np.diff(time) <= 0))
            P.add(f"{key} time", f"is not increasing: time[{j + 1}] = {float(time[j + 1])!r} "
                                 f"<= time[{j}] = {float(time[j])!r}")
            time = None
    if time is None:
        return None, None
    T = len(time)
    hand_pos = _array(d.hand_pos, f"{key} hand_pos", 3, P, T)
    hand_quat = _wxyz(_array(d.hand_quat, f"{key} hand_quat", 4, P, T), quat_order,
                      f"{key} hand_quat", P)
    names = list(d.joint_names)
    if d.joints is None and not names:
        joints = np.zeros((T, 0))
    else:
        joints = _array(d.joints, f"{key} joints", len(names), P, T)
        if len(set(names)) != len(names) or not all(isinstance(n, str) and n for n in names):
            P.add(f"{key} joint_names", f"are {names!r}, expected unique non-empty strings")
    objects = []
    if not isinstance(d.objects, Sequence) or isinstance(d.objects, str) or not d.objects:
        P.add(f"{key} objects", "must be a non-empty list of ObjectArrays")
    else:
        for k, o in enumerate(d.objects):
            okey = f"{key} object o{k + 1}"
            if not isinstance(o, ObjectArrays):
                P.add(okey, f"is {type(o).__name__}, expected ObjectArrays")
                continue
            okey = f"{okey} ({o.name})"
            pos = np.asarray(o.position, dtype=np.float64) if o.position is not None else None
            quat = np.asarray(o.quat, dtype=np.float64) if o.quat is not None else None
            if pos is not None and pos.shape == (3,):
                pos = np.tile(pos, (T, 1))
            if quat is not None and quat.shape == (4,):
                quat = np.tile(quat, (T, 1))
            pos = _array(pos, f"{okey} position", 3, P, T)
            quat = _wxyz(_array(quat, f"{okey} quat", 4, P, T), quat_order, f"{okey} quat", P)
            model = _model_track(o.model, f"{okey} model", P)
            objects.append((o, pos, quat, model))
    segments = _segments(d.segments, time, skills, unit, f"{key} segments", P)
    if len(P.items) > n0:
        return None, None
    resampled = None
    if np.diff(time).max() > (1.0 + 1e-6) / MIN_RATE_HZ:
        t_new = _resample(time, rate_hz)
        t_at = np.minimum(t_new, time[-1])  # a sample past the recording holds its last
        resampled = {"samples": T, "rate_hz": (T - 1) / float(time[-1] - time[0])}
        hand_pos, joints = _interp(t_at, time, hand_pos), _interp(t_at, time, joints)
        hand_quat = _slerp(t_at, time, hand_quat)
        objects = [(o, _interp(t_at, time, pos), _slerp(t_at, time, quat), model)
                   for o, pos, quat, model in objects]
        time = t_new
    end = time[-1] if resampled is None else float(t_at[-1])  # the recording's last stamp
    # a segment to the recording's end ends at the last sample (which holds its last values)
    segs = {s: (_nearest(time, a), len(time) - 1 if b >= end else _nearest(time, b))
            for s, (a, b) in segments.items()}
    if unit == "samples" and resampled is None:  # exactly the given indices
        segs = {s: (int(a), int(b)) for s, (a, b) in d.segments.items()}
    tracks = {}
    for k, (o, pos, quat, (points, normals, labels, part_names)) in enumerate(objects):
        tracks[f"o{k + 1}"] = ObjectTrack(
            name=o.name, role=o.role, pose=np.concatenate([pos, quat], axis=1), points=points,
            normals=normals, gt_part=labels, part_names=part_names)
    demo = Demo(time=time, joint_pos=joints, hand_pos=hand_pos, hand_quat=hand_quat,
                objects=tracks, segments={s: segs[s] for s in skills},
                object_set=int(d.object_set), arm=arm, seed=int(d.seed), joint_names=names)
    return demo, resampled


def task_from_arrays(task: str, skills: Sequence[str], demos: Sequence[DemoArrays], *,
                     quat_order: str, segment_unit: str = "samples",
                     relevance: Mapping | None = None, rate_hz: float = MIN_RATE_HZ,
                     arm: str = "right", seed: int = 0, attrs: Mapping | None = None,
                     source: str = "arrays") -> TaskData:
    """A task's :class:`TaskData` from its demos' arrays (module docstring).

    ``quat_order``: "wxyz" or "xyzw", the order of every quaternion given (hand and objects);
    ``segment_unit``: "samples" or "seconds"; ``relevance``: the skills' known relevant features
    (skill -> component -> terms, as the task file's ``relevance``; default none known);
    ``rate_hz``: the grid of a demo resampled for being slower than 30 Hz; ``arm``: "right" or
    "left", the arm that moved the hand. ``source`` prefixes every problem. Raises
    :class:`DatasetError` listing every problem found (each names the demo and the array).
    """
    P = Problems(source)
    if quat_order not in QUAT_ORDERS:
        P.add("quat_order", f"is {quat_order!r}, expected one of {QUAT_ORDERS}")
    if segment_unit not in SEGMENT_UNITS:
        P.add("segment_unit", f"is {segment_unit!r}, expected one of {SEGMENT_UNITS}")
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, int | float) or \
            not rate_hz >= MIN_RATE_HZ or not math.isfinite(rate_hz):
        P.add("rate_hz", f"is {rate_hz!r}, expected a finite rate >= {MIN_RATE_HZ:g} Hz")
    if isinstance(skills, str) or not skills or len(set(skills)) != len(skills):
        P.add("skills", f"are {skills!r}, expected a list of distinct skill names")
    if not isinstance(demos, Sequence) or not demos:
        P.add("demos", "must be a non-empty list of DemoArrays")
    if P.items:
        raise P.error()
    out, resampled = [], {}
    for i, d in enumerate(demos):
        demo, info = _demo(d, i, list(skills), quat_order, segment_unit, float(rate_hz), arm, P)
        out.append(demo)
        if info is not None:
            resampled[f"demo_{i}"] = info
    counts = {len(d.objects) for d in demos if isinstance(d, DemoArrays)
              and isinstance(d.objects, Sequence)}
    if len(counts) > 1:
        P.add("demos", f"have different numbers of objects {sorted(counts)}: every demo needs "
                       "the same objects in the same order")
    if P.items:
        raise P.error()
    extra = dict(attrs or {})
    extra["import"] = {**dict(extra.get("import") or {}), "source": source,
                       "quat_order": quat_order, "segment_unit": segment_unit,
                       "resampled": resampled, "rate_hz": float(rate_hz)}
    data = TaskData(task=task, skills=list(skills), demos=out, relevance=dict(relevance or {}),
                    seed=int(seed), attrs=extra)
    return data


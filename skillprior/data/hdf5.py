"""The task file: one HDF5 file per task, laid out like robomimic's.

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

HDF5 layout (format "skillprior.task", version 4)
-------------------------------------------------
::

    /
    └── data                        attrs: format="skillprior.task", format_version=4,
        │                                  task (str), skills (JSON list), relevance (JSON),
        │                                  seed (int64), attrs (JSON, generator settings),
        │                                  package_versions (JSON), num_demos, total (Σ T),
        │                                  checksum (str, see below)
        ├── demo_0                  attrs: num_samples (=T), segments (JSON {skill: [s, e]}),
        │   │                              object_set (int64), arm ("right"|"left"),
        │   │                              seed (int64), joint_names (JSON list, J >= 0)
        │   ├── time        (T,)    float64  seconds, strictly increasing, every step <= 1/30 s
        │   ├── joint_pos   (T, J)  float64  the robot's joints named by joint_names (the PR2:
        │   │                                torso lift + 7 arm joints, pytorch-kinematics order)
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
refused with an error that says to generate them again. Version 3 differs from 4 only in
requiring exactly 8 joints (the simulated PR2's); it is read as it is (its 8 joints are one
robot's). Version 4 lets a demo record any number of joints, none included (demonstrations
imported from another robot, :mod:`skillprior.data.arrays`). Nothing records a time stamp, so the
same data gives the same array contents (and in practice the same bytes) every time.

``kinect`` and ``perceived`` go together: a demo has either both (the frames, and every object's
perceived model and poses) or neither, and so does every demo of a file.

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
import os
import platform
import re
import secrets
from collections.abc import Callable
from contextlib import suppress
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from skillprior.data.checks import (
    ARMS,
    KINECT_FLOAT,
    KINECT_INT,
    OBJECT_KEY,
    PERCEIVED_FLOAT,
    PERCEIVED_INT,
    Problems,
    check_str,
    check_str_list,
    check_task,
    coerce_segments,
    coerce_task,
    is_int,
)
from skillprior.data.demonstration import (
    DatasetError,
    DatasetLockedError,
    Demo,
    KinectFrames,
    ObjectTrack,
    PerceivedObject,
    TaskData,
)

__all__ = ["FORMAT", "FORMAT_VERSION", "package_versions", "read_task", "validate",
           "write_task"]

FORMAT = "skillprior.task"
FORMAT_VERSION = 4
READ_VERSIONS = (3, 4)
"""Versions :func:`read_task` understands (1 and 2 predate the head-Kinect records: refused;
3 is 4 with exactly the PR2's 8 joints, which 4 reads as one robot among others)."""
KINECT_VERSION = 3  # the first version with the head-Kinect records
OLD_VERSIONS = (1, 2)
CHECKSUM_ATTR = "checksum"
COMPRESS_MIN_SIZE = 1024
_PACKAGES = ("numpy", "h5py", "torch", "sapien", "skillprior")
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_DEMO_RE = re.compile(r"demo_(0|[1-9][0-9]*)")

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
            for key in PERCEIVED_FLOAT + PERCEIVED_INT:
                _put(pg, key, getattr(o.perceived, key))
    if d.kinect is not None:
        kg = g.create_group("kinect")
        kg.attrs["settings"] = _json(d.kinect.settings)
        for key in KINECT_FLOAT + KINECT_INT:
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
    P = Problems(os.fspath(path))
    canon = coerce_task(data, P)
    if canon is not None:
        check_task(canon, P)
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


def _attr(g: h5py.Group, name: str, kind: str, key: str, P: Problems) -> Any:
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
        if isinstance(v, np.ndarray) or not is_int(v):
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


def _dataset(g: h5py.Group, name: str, kind: str, key: str, P: Problems) -> np.ndarray | None:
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
             P: Problems, first: int) -> list[str]:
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


def _optional_group(g: h5py.Group, name: str, read: Callable[[h5py.Group, str, Problems], Any],
                    key: str, P: Problems) -> Any:
    """``read(g[name], f"{key}/{name}", P)`` where ``g`` has a group ``name``; None where it has
    nothing by that name, or (a problem noted) something that is not a group."""
    if name not in g:
        return None
    if not isinstance(g[name], h5py.Group):
        P.add(f"{key}/{name}", "is not a group")
        return None
    return read(g[name], f"{key}/{name}", P)


def _read_perceived(g: h5py.Group, key: str, P: Problems) -> PerceivedObject:
    kw = {f: _dataset(g, f, "f", key, P) for f in PERCEIVED_FLOAT}
    kw |= {f: _dataset(g, f, "i", key, P) for f in PERCEIVED_INT}
    return PerceivedObject(**kw)


def _read_kinect(g: h5py.Group, key: str, P: Problems) -> KinectFrames:
    kw = {f: _dataset(g, f, "f", key, P) for f in KINECT_FLOAT}
    kw |= {f: _dataset(g, f, "i", key, P) for f in KINECT_INT}
    settings = _attr(g, "settings", "json", key, P)
    if settings is not None and not isinstance(settings, dict):
        P.add(f"{key} attribute 'settings'", f"is {type(settings).__name__}, expected a JSON "
                                             "object")
        settings = None
    return KinectFrames(**kw, settings=settings or {})


def _read_object(g: h5py.Group, key: str, P: Problems) -> ObjectTrack:
    pn = _attr(g, "part_names", "json", key, P)
    perceived = _optional_group(g, "perceived", _read_perceived, key, P)
    return ObjectTrack(
        name=_attr(g, "name", "str", key, P),
        role=_attr(g, "role", "str", key, P),
        pose=_dataset(g, "pose", "f", key, P),
        points=_dataset(g, "points", "f", key, P),
        normals=_dataset(g, "normals", "f", key, P),
        gt_part=_dataset(g, "gt_part", "i", key, P),
        part_names=None if pn is None else check_str_list(pn, f"{key} attribute 'part_names'",
                                                           P),
        perceived=perceived,
    )


def _read_demo(g: h5py.Group, key: str, P: Problems) -> Demo:
    objects = None
    if "objects" not in g or not isinstance(g["objects"], h5py.Group):
        P.add(f"{key}/objects", "is missing (expected a group)")
    else:
        og = g["objects"]
        objects = {}
        for name in _members(og, OBJECT_KEY, "objects", "o", f"{key}/objects", P, 1):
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
        segments=None if segs is None else coerce_segments(
            segs, f"{key} attribute 'segments'", P),
        object_set=_attr(g, "object_set", "int", key, P),
        arm=_attr(g, "arm", "str", key, P),
        seed=_attr(g, "seed", "int", key, P),
        joint_names=None if jn is None else check_str_list(
            jn, f"{key} attribute 'joint_names'", P),
        kinect=kinect,
    )
    n = _attr(g, "num_samples", "int", key, P)
    if n is not None and d.time is not None and d.time.ndim == 1 and n != d.time.shape[0]:
        P.add(f"{key} attribute 'num_samples'", f"is {n}, but time has {d.time.shape[0]} samples")
    if d.arm is not None:
        d.arm = check_str(d.arm, f"{key} attribute 'arm'", P, ARMS)
    return d


def _read_open(f: h5py.File, P: Problems,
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
              f"is {version}: the file predates format version {KINECT_VERSION} (the head "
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
        skills=None if skills is None else check_str_list(
            skills, "data attribute 'skills'", P),
        demos=demos,
        relevance=_attr(g, "relevance", "json", "data", P),
        seed=_attr(g, "seed", "int", "data", P),
        attrs=attrs,
    )


def _read(path: str | os.PathLike) -> tuple[TaskData | None, Problems]:
    p = Path(path)
    P = Problems(os.fspath(path))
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
        check_task(data, P)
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

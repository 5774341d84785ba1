"""Import demonstrations from a robomimic-style HDF5 file, with a key mapping.

    summary = import_robomimic("demos.hdf5", "mapping.yaml", "push_box.h5")

The source holds ``data/demo_<n>`` groups (read in the order of ``n``), each with ``obs/<key>``
arrays of T samples; ``next_obs``, ``actions``, ``rewards``, ``dones``, ``mask`` and
``data.attrs["env_args"]`` are not needed (``env_args``, when present, is kept in the task
file's ``attrs["import"]``). Which keys hold what is the mapping's (a YAML file or a dict):

.. code-block:: yaml

    task: push_box                  # the task's name
    skills: [push]                  # in execution order
    quat_order: xyzw                # the order of every quaternion below (robosuite: xyzw)
    time: {fps: 20}                 # or {timestamps: <key>} holding (T,) seconds
    hand: {position: robot0_eef_pos, orientation: robot0_eef_quat}   # (T, 3) m, (T, 4)
    joints: {key: robot0_joint_pos, names: [j1, j2, j3, j4, j5, j6, j7]}  # optional
    objects:                        # o1, o2, ... in this order
      - name: box
        role: target
        position: box_pos           # (T, 3), or pose: <key> with (T, 7) xyz + quaternion
        orientation: box_quat       # (T, 4)
        points: box_cloud           # (P, 3) or (T, P, 3) (the first sample's)
        points_frame: object        # object | base (then moved into the object frame by the
                                    # object's first pose)
        labels: box_cloud_labels    # optional (P,) or (T, P) int, -1 none, with part_names
        part_names: [side, top]
      - name: target_pad
        model_file: pad.obj         # instead of points: .obj mesh, .npy (P, 3) or .npz with
                                    # points [normals labels part_names], beside the mapping
    segments: {whole: push}         # one-skill task: the whole demo; or
                                    # {attr: <demo attribute>, unit: samples | seconds}, JSON
                                    # {skill: [start, end]}; or {key: <key>}: (T,) int, the
                                    # index into skills of each sample (-1: none)
    relevance: {}                   # optional, the task file's relevance format
    arm: right                      # optional
    rate_hz: 30                     # optional: the grid of a recording slower than 30 Hz

A key is ``obs/<key>`` when it is a bare name, else a path inside the demo group (e.g.
``states`` or ``obs/agentview/points``). An object without ``points`` or ``model_file`` has no
model (it is its frame's origin). Units and frames as in :mod:`skillprior.data.arrays`: metres,
seconds, every pose in the robot base frame.

Errors (:class:`DatasetError`, nothing written): a mapping entry that is unknown, missing or
names a key twice; a required key missing from a demo (the error names the key and the demo);
and every problem :func:`skillprior.data.arrays.task_from_arrays` finds. The task file is
written by :func:`skillprior.data.write_task` (atomically, checked).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from skillprior.data.arrays import (
    QUAT_ORDERS,
    SEGMENT_UNITS,
    DemoArrays,
    ObjectArrays,
    ObjectModel,
    mesh_model,
    task_from_arrays,
)
from skillprior.data.checks import MIN_RATE_HZ
from skillprior.data.demonstration import DatasetError
from skillprior.data.hdf5 import write_task

__all__ = ["MAPPING_KEYS", "import_robomimic", "load_mapping", "read_mesh_obj"]

MAPPING_KEYS = ("task", "skills", "quat_order", "time", "hand", "joints", "objects", "segments",
                "relevance", "arm", "rate_hz")
_REQUIRED = ("task", "skills", "quat_order", "time", "hand", "objects", "segments")
_OBJECT_KEYS = ("name", "role", "position", "orientation", "pose", "points", "points_frame",
                "labels", "part_names", "model_file")
_DEMO_RE = re.compile(r"demo_(0|[1-9][0-9]*)")


def _fail(where: str, msg: str) -> DatasetError:
    return DatasetError(f"{where}: {msg}")


def _section(m: Mapping, name: str, allowed: tuple[str, ...], where: str) -> dict:
    v = m.get(name)
    if not isinstance(v, Mapping):
        raise _fail(where, f"mapping entry {name!r} must be a dict, got {v!r}")
    unknown = [k for k in v if k not in allowed]
    if unknown:
        raise _fail(where, f"mapping entry {name!r} has unknown keys {unknown} (allowed: "
                           f"{list(allowed)})")
    return dict(v)


def load_mapping(mapping: str | os.PathLike | Mapping) -> tuple[dict, Path]:
    """The mapping as a checked dict and the directory its model files are relative to."""
    if isinstance(mapping, Mapping):
        m, base, where = dict(mapping), Path.cwd(), "mapping"
    else:
        from omegaconf import OmegaConf

        path = Path(mapping)
        if not path.is_file():
            raise DatasetError(f"{path}: mapping file not found")
        try:
            m = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
        except Exception as e:  # yaml's and omegaconf's errors: name the file
            raise DatasetError(f"{path}: not a valid YAML mapping: {e}") from e
        base, where = path.parent, str(path)
        if not isinstance(m, dict):
            raise DatasetError(f"{path}: the mapping must be a YAML dict, got {type(m).__name__}")
    unknown = [k for k in m if k not in MAPPING_KEYS]
    missing = [k for k in _REQUIRED if k not in m]
    if unknown or missing:
        raise _fail(where, f"mapping has unknown entries {unknown} and lacks {missing} (entries: "
                           f"{list(MAPPING_KEYS)}; required: {list(_REQUIRED)})")
    if m["quat_order"] not in QUAT_ORDERS:
        raise _fail(where, f"mapping entry 'quat_order' is {m['quat_order']!r}, expected one of "
                           f"{QUAT_ORDERS}")
    time = _section(m, "time", ("timestamps", "fps"), where)
    if (time.get("timestamps") is None) == (time.get("fps") is None):
        raise _fail(where, "mapping entry 'time' needs exactly one of 'timestamps' (a key) and "
                           "'fps' (samples per second)")
    if time.get("fps") is not None and not (isinstance(time["fps"], int | float)
                                            and time["fps"] > 0):
        raise _fail(where, f"mapping entry 'time.fps' is {time['fps']!r}, expected a rate > 0")
    hand = _section(m, "hand", ("position", "orientation"), where)
    if "joints" in m and m["joints"] is not None:
        if not _section(m, "joints", ("key", "names"), where).get("key"):
            raise _fail(where, "mapping entry 'joints' needs 'key', the (T, J) joint positions")
    segs = _section(m, "segments", ("whole", "attr", "key", "unit"), where)
    ways = [k for k in ("whole", "attr", "key") if segs.get(k) is not None]
    if len(ways) != 1:
        raise _fail(where, "mapping entry 'segments' needs exactly one of 'whole' (the skill of "
                           "the whole demo), 'attr' (a demo attribute) and 'key' (per-sample "
                           f"skill indices), got {ways}")
    if segs.get("unit", "samples") not in SEGMENT_UNITS or (
            segs.get("unit") is not None and segs.get("attr") is None):
        raise _fail(where, f"mapping entry 'segments.unit' is {segs.get('unit')!r}: it goes with "
                           f"'segments.attr', one of {SEGMENT_UNITS}")
    if segs.get("whole") is not None and len(m["skills"]) != 1:
        raise _fail(where, f"mapping entry 'segments.whole' is for a one-skill task; the task "
                           f"has skills {m['skills']}")
    objects = m["objects"]
    if not isinstance(objects, list) or not objects:
        raise _fail(where, "mapping entry 'objects' must be a non-empty list")
    named: dict[str, str] = {}  # key -> the mapping entry naming it

    def name_key(key: Any, entry: str) -> None:
        if key is None:
            return
        if not isinstance(key, str) or not key:
            raise _fail(where, f"mapping entry {entry!r} is {key!r}, expected a key name")
        full = _path(key)
        if full in named:
            raise _fail(where, f"mapping names key {key!r} twice: {named[full]!r} and {entry!r}")
        named[full] = entry

    for k in ("position", "orientation"):
        if hand.get(k) is None:
            raise _fail(where, f"mapping entry 'hand.{k}' is missing")
        name_key(hand[k], f"hand.{k}")
    name_key(time.get("timestamps"), "time.timestamps")
    name_key((m.get("joints") or {}).get("key"), "joints.key")
    name_key(segs.get("key"), "segments.key")
    for i, o in enumerate(objects):
        e = f"objects[{i}]"
        if not isinstance(o, Mapping) or not o.get("name"):
            raise _fail(where, f"mapping entry {e!r} must be a dict with a 'name'")
        unknown = [k for k in o if k not in _OBJECT_KEYS]
        if unknown:
            raise _fail(where, f"mapping entry {e!r} has unknown keys {unknown} (allowed: "
                               f"{list(_OBJECT_KEYS)})")
        if (o.get("pose") is None) == (o.get("position") is None or
                                       o.get("orientation") is None):
            raise _fail(where, f"mapping entry {e!r} needs 'pose' (T, 7) or both 'position' "
                               "and 'orientation'")
        if o.get("points") is not None and o.get("model_file") is not None:
            raise _fail(where, f"mapping entry {e!r} gives both 'points' and 'model_file'")
        if o.get("points_frame", "object") not in ("object", "base"):
            raise _fail(where, f"mapping entry '{e}.points_frame' is {o['points_frame']!r}, "
                               "expected 'object' or 'base'")
        for k in ("pose", "position", "orientation", "points", "labels"):
            name_key(o.get(k), f"{e}.{k}")
    return m, base


def _mapped_keys(m: Mapping) -> list[str]:
    """Every key the (checked) mapping names."""
    keys = [m["hand"]["position"], m["hand"]["orientation"], m["time"].get("timestamps"),
            (m.get("joints") or {}).get("key"), m["segments"].get("key")]
    keys += [o.get(k) for o in m["objects"] for k in ("pose", "position", "orientation",
                                                     "points", "labels")]
    return [k for k in keys if k is not None]


def _path(key: str) -> str:
    return key if "/" in key else f"obs/{key}"


def _read(g: h5py.Group, key: str, entry: str, where: str) -> np.ndarray:
    """The array at ``key`` of demo group ``g``; an error naming the key, entry and demo."""
    path = _path(key)
    if path not in g or not isinstance(g[path], h5py.Dataset):
        raise _fail(where, f"{path} is missing (mapping entry {entry!r})")
    return g[path][()]


def read_mesh_obj(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), faces (F, 3)) of a Wavefront OBJ file (polygons fan-triangulated)."""
    verts, faces = [], []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                verts.append([float(x) for x in parts[1:4]])
            elif parts[0] == "f":
                idx = [int(p.split("/")[0]) for p in parts[1:]]
                idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
                faces += [[idx[0], idx[j], idx[j + 1]] for j in range(1, len(idx) - 1)]
    return np.array(verts, dtype=np.float64).reshape(-1, 3), np.array(faces, dtype=np.int64)


def _model_file(path: Path, where: str) -> ObjectModel:
    if not path.is_file():
        raise _fail(where, f"model file {path} not found")
    if path.suffix == ".obj":
        return mesh_model(*read_mesh_obj(path))
    if path.suffix == ".npy":
        return ObjectModel(np.load(path, allow_pickle=False))
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as z:
            if "points" not in z:
                raise _fail(where, f"model file {path} has no array 'points'")
            return ObjectModel(z["points"], z["normals"] if "normals" in z else None,
                               z["labels"] if "labels" in z else None,
                               [str(s) for s in z["part_names"]] if "part_names" in z else ())
    raise _fail(where, f"model file {path}: expected .obj, .npy or .npz")


def _quat_wxyz(q: np.ndarray, order: str) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q if order == "wxyz" else np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def _object(g: h5py.Group, o: Mapping, m: Mapping, base: Path, where: str,
            models: dict) -> ObjectArrays:
    e = f"objects[{m['objects'].index(o)}]"
    if o.get("pose") is not None:
        pose = np.asarray(_read(g, o["pose"], f"{e}.pose", where), dtype=np.float64)
        if pose.ndim != 2 or pose.shape[1] != 7:
            raise _fail(where, f"{_path(o['pose'])} has shape {pose.shape}, expected (T, 7)")
        pos, quat = pose[:, :3], pose[:, 3:]
    else:
        pos = _read(g, o["position"], f"{e}.position", where)
        quat = _read(g, o["orientation"], f"{e}.orientation", where)
    model = None
    if o.get("model_file") is not None:
        file = base / str(o["model_file"])
        if file not in models:
            models[file] = _model_file(file, where)
        model = models[file]
    elif o.get("points") is not None:
        points = np.asarray(_read(g, o["points"], f"{e}.points", where), dtype=np.float64)
        points = points[0] if points.ndim == 3 else points
        labels = None
        if o.get("labels") is not None:
            labels = np.asarray(_read(g, o["labels"], f"{e}.labels", where))
            labels = labels[0] if labels.ndim == 2 else labels
        if o.get("points_frame", "object") == "base" and points.ndim == 2 and \
                points.shape[-1] == 3 and np.ndim(pos) == 2 and np.ndim(quat) == 2:
            from skillprior.geometry import quat_to_matrix

            q0 = _quat_wxyz(quat[0], m["quat_order"])
            if np.isfinite(q0).all() and np.linalg.norm(q0) > 0 and np.isfinite(pos[0]).all():
                points = (points - pos[0]) @ quat_to_matrix(q0)  # R^T (p - t), row-wise
        model = ObjectModel(points, None, labels, tuple(o.get("part_names") or ()))
    return ObjectArrays(str(o["name"]), pos, quat, model, str(o.get("role") or "object"))


def _attr_json(g: h5py.Group, name: str, where: str) -> Any:
    if name not in g.attrs:
        raise _fail(where, f"attribute {name!r} is missing (mapping entry 'segments.attr')")
    v = g.attrs[name]
    if isinstance(v, bytes):
        v = v.decode("utf-8")
    try:
        return json.loads(v) if isinstance(v, str) else v
    except ValueError as e:
        raise _fail(where, f"attribute {name!r} is not valid JSON: {e}") from e


def _segments_from_index(index: np.ndarray, skills: list, where: str, key: str) -> dict:
    index = np.asarray(index).reshape(-1)
    if index.dtype.kind not in "iu":
        raise _fail(where, f"{_path(key)} has dtype {index.dtype}, expected integer skill "
                           "indices")
    out = {}
    for k, s in enumerate(skills):
        hits = np.flatnonzero(index == k)
        if hits.size == 0:
            raise _fail(where, f"{_path(key)} marks no sample of skill {s!r} (index {k})")
        if hits[-1] - hits[0] + 1 != hits.size:
            raise _fail(where, f"{_path(key)} marks skill {s!r} in more than one run of samples")
        out[s] = (int(hits[0]), int(hits[-1]))
    return out


def _demo(g: h5py.Group, m: Mapping, base: Path, where: str, models: dict) -> DemoArrays:
    hand_pos = _read(g, m["hand"]["position"], "hand.position", where)
    hand_quat = _read(g, m["hand"]["orientation"], "hand.orientation", where)
    T = len(hand_pos)
    time = m["time"]
    if time.get("timestamps") is not None:
        t = _read(g, time["timestamps"], "time.timestamps", where)
    else:
        t = np.arange(T) / float(time["fps"])
    joints, names = None, ()
    if m.get("joints"):
        joints = _read(g, m["joints"]["key"], "joints.key", where)
        n = joints.shape[1] if joints.ndim == 2 else 0
        names = tuple(m["joints"].get("names") or (f"joint_{j}" for j in range(n)))
    segs = m["segments"]
    if segs.get("whole") is not None:
        segments = {segs["whole"]: (0, T - 1)}
    elif segs.get("attr") is not None:
        segments = _attr_json(g, segs["attr"], where)
        if isinstance(segments, Mapping):
            segments = {k: tuple(v) if isinstance(v, list) else v for k, v in segments.items()}
    else:
        segments = _segments_from_index(_read(g, segs["key"], "segments.key", where),
                                        list(m["skills"]), where, segs["key"])
    objects = [_object(g, o, m, base, where, models) for o in m["objects"]]
    return DemoArrays(t, hand_pos, hand_quat, objects, segments, joints, names)


def import_robomimic(src: str | os.PathLike, mapping: str | os.PathLike | Mapping,
                     out: str | os.PathLike, *, progress: bool = False) -> dict:
    """Read every demo of ``src`` through ``mapping``, write the task file ``out`` (atomically,
    nothing written on any error) and return a JSON-ready summary of what was read and written."""
    from tqdm.auto import tqdm

    src, out = Path(src), Path(out)
    m, base = load_mapping(mapping)
    if not src.is_file():
        raise DatasetError(f"{src}: no such file")
    try:
        f = h5py.File(src, "r")
    except OSError as e:
        raise DatasetError(f"{src}: cannot be opened as HDF5: {e}") from e
    models: dict = {}
    with f:
        if "data" not in f or not isinstance(f["data"], h5py.Group):
            raise DatasetError(f"{src}: has no group 'data' (robomimic files hold data/demo_<n>)")
        names = sorted((n for n in f["data"] if _DEMO_RE.fullmatch(n)), key=lambda n: int(n[5:]))
        if not names:
            raise DatasetError(f"{src}: data holds no demo_<n> groups")
        used = {_path(k).split("/")[0] for k in _mapped_keys(m)}
        not_read = sorted({k for n in names for k in f["data"][n] if k not in used})
        env_args = f["data"].attrs.get("env_args")
        if isinstance(env_args, bytes):
            env_args = env_args.decode("utf-8", "replace")
        demos = [_demo(f["data"][n], m, base, f"{src}: data/{n}", models)
                 for n in tqdm(names, desc=f"import {src.name}", unit="demo",
                               disable=not progress)]
    source_attrs = {"format": "robomimic", "file": src.name, "demos": names}
    if env_args is not None:
        try:
            source_attrs["env_args"] = json.loads(env_args)
        except (TypeError, ValueError):
            source_attrs["env_args"] = str(env_args)
    try:
        data = task_from_arrays(
            str(m["task"]), list(m["skills"]), demos, quat_order=m["quat_order"],
            segment_unit=str(m["segments"].get("unit") or "samples"),
            relevance=m.get("relevance") or {}, rate_hz=float(m.get("rate_hz") or MIN_RATE_HZ),
            arm=str(m.get("arm") or "right"), source=str(src),
            attrs={"import": source_attrs})
    except DatasetError as e:  # name the source's demo groups, not the list positions
        msg = re.sub(r"\bdemo (\d+)\b", lambda x: f"data/{names[int(x.group(1))]}", str(e))
        raise DatasetError(msg, [re.sub(r"\bdemo (\d+)\b",
                                        lambda x: f"data/{names[int(x.group(1))]}", p)
                                 for p in e.problems]) from e
    write_task(out, data)
    d0 = data.demos[0]
    return {"format": "robomimic", "source": str(src), "out": str(out), "task": data.task,
            "skills": data.skills, "demos": len(data.demos),
            "samples": int(sum(d.time.shape[0] for d in data.demos)),
            "objects": {k: o.name for k, o in d0.objects.items()},
            "model_points": {k: int(o.points.shape[0]) for k, o in d0.objects.items()},
            "joints": len(d0.joint_names),
            "resampled": sorted(data.attrs["import"]["resampled"]),
            "not_read": not_read}

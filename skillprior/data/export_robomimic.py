"""A task file as a robomimic dataset (one HDF5 file that robomimic's ``SequenceDataset`` reads).

Writing needs h5py alone; reading it back with robomimic needs the ``robomimic`` extra
(robomimic 0.3.0). Units: metres, seconds, radians; frame: ``base_link``; quaternions **xyzw**
(the task file's wxyz, converted); see :mod:`skillprior.data.export_frames`.

Layout
------
::

    data                      attrs: total (Σ T), env_args (JSON), task, skills (JSON list),
    │                                relevance (JSON), point_count, point_seed,
    │                                quaternion_order="xyzw", frame="base_link",
    │                                units="m, s, rad", source (the task file's name)
    ├── demo_0                attrs: num_samples (T), segments (JSON {skill: [start, end]}),
    │   │                            skills (JSON list), object_set, arm, seed,
    │   │                            joint_names (JSON), objects (JSON {slot: {name, role,
    │   │                            part_names}})
    │   ├── obs/<key>         (T, ...)  hand_pos, hand_quat, joint_pos (where J > 0), <slot>_pos,
    │   │                               <slot>_quat, <slot>_points (T, N, 3), skill_index (T,);
    │   │                               with the head Kinect's records also <slot>_tracked_pos,
    │   │                               <slot>_tracked_quat, <slot>_perceived_points
    │   ├── next_obs/<key>    (T, ...)  obs shifted by one sample (the last one repeated)
    │   ├── actions           (T, 7)    next hand pose, absolute: xyz + xyzw in base_link
    │   ├── rewards, dones    (T,)      1 at the last sample (a successful demo), else 0
    │   ├── object_models/<slot>        the N resampled model points in the object frame:
    │   │                               points (N, 3), gt_part (N,) int64, rows (N,) (model
    │   │                               rows drawn); attrs part_names (JSON)
    │   └── object_models/<slot>_perceived   (with the head Kinect's records) perception's
    │                                   model, likewise, and kind (N,) (0 seen, 1 side,
    │                                   2 bottom, 3 stand-in)
    └── demo_<N-1> ...
    mask/train, mask/valid    byte strings (demo names): a seeded split, ``valid_share`` of
                              the demos in valid (at least one when there are two or more)
    mask/object_set_<k>       the demos of each object set

``env_args``: ``{"env_name": <task>, "type": 2, "env_kwargs": {...}}``; ``type`` is robomimic's
environment kind (1 robosuite, 2 gym, 3 ig_momart), 2 the nearest (an environment made by its
name); no environment of that name is registered, so robomimic's rollouts need one (training
with rollouts off reads the file as it is). ``env_kwargs`` holds what regenerates the scene
with skillprior's generator: the task, the file's seed, each demo's seed, object set and arm,
and the generator's settings (with the table).
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
from tqdm import tqdm

from skillprior.data.demonstration import TaskData
from skillprior.data.export_frames import demo_arrays, joint_count, object_slots

__all__ = ["ENV_TYPE", "env_args", "obs_keys", "write_robomimic"]

ENV_TYPE = 2
"""robomimic's environment kind written to ``env_args`` (see the module docstring)."""


def _json(x) -> str:
    return json.dumps(x, allow_nan=False, ensure_ascii=False)


def obs_keys(data: TaskData) -> list[str]:
    """The observation keys of the export of ``data``."""
    keys = ["hand_pos", "hand_quat"] + (["joint_pos"] if joint_count(data) else [])
    perceived = bool(data.demos) and data.demos[0].kinect is not None
    for slot in object_slots(data):
        keys += [f"{slot}_pos", f"{slot}_quat", f"{slot}_points"]
        if perceived:
            keys += [f"{slot}_tracked_pos", f"{slot}_tracked_quat", f"{slot}_perceived_points"]
    return [*keys, "skill_index"]


def env_args(data: TaskData) -> dict:
    """robomimic's ``env_args`` of the export of ``data``."""
    generator = {k: v for k, v in data.attrs.items() if k != "package_versions"}
    return {"env_name": data.task, "type": ENV_TYPE, "env_kwargs": {
        "simulator": "skillprior", "task": data.task, "seed": int(data.seed),
        "skills": list(data.skills),
        "demos": [{"seed": int(d.seed), "object_set": int(d.object_set), "arm": d.arm,
                   "objects": {s: d.objects[s].name for s in object_slots(data)}}
                  for d in data.demos],
        "generator": generator,
        "package_versions": data.attrs.get("package_versions")}}


def split(n: int, valid_share: float, seed: int) -> tuple[list[int], list[int]]:
    """(train, valid) demo indices, sorted: a seeded permutation's first share is valid."""
    n_valid = 0
    if n >= 2 and valid_share > 0:
        n_valid = min(n - 1, max(1, round(valid_share * n)))
    order = np.random.default_rng([int(seed), 2]).permutation(n)
    return sorted(order[n_valid:].tolist()), sorted(order[:n_valid].tolist())


def _put(g: h5py.Group, key: str, a: np.ndarray) -> None:
    kw = {"track_times": False}
    if a.size >= 1024:
        kw.update(chunks=True, compression="gzip", compression_opts=4, shuffle=True)
    g.create_dataset(key, data=a, **kw)


def _names(indices: list[int]) -> np.ndarray:
    return np.array([f"demo_{i}".encode() for i in indices], dtype="S")


def write_robomimic(data: TaskData, path: Path, *, points: int = 512, seed: int = 0,
                    valid_share: float = 0.1, progress: bool = True,
                    source: str = "") -> list[str]:
    """Write the robomimic file of ``data`` to ``path`` (a new file); returns its obs keys."""
    keys = obs_keys(data)
    with h5py.File(path, "x") as f:
        g = f.create_group("data")
        total = 0
        for i, d in enumerate(tqdm(data.demos, desc=f"robomimic {data.task}", unit="demo",
                                   disable=not progress)):
            a = demo_arrays(d, data.skills, points, seed)
            h = g.create_group(f"demo_{i}")
            h.attrs["num_samples"] = np.int64(a.length)
            h.attrs["segments"] = _json({k: list(v) for k, v in d.segments.items()})
            h.attrs["skills"] = _json(data.skills)
            h.attrs["object_set"] = np.int64(d.object_set)
            h.attrs["arm"] = d.arm
            h.attrs["seed"] = np.int64(d.seed)
            h.attrs["joint_names"] = _json(d.joint_names)
            h.attrs["objects"] = _json({s: {"name": d.objects[s].name, "role": d.objects[s].role,
                                            "part_names": d.objects[s].part_names}
                                        for s in object_slots(data)})
            obs, nxt = h.create_group("obs"), h.create_group("next_obs")
            for k in keys:
                v = a.obs[k]
                _put(obs, k, v)
                _put(nxt, k, np.concatenate([v[1:], v[-1:]], axis=0))
            _put(h, "actions", a.actions)
            _put(h, "rewards", a.rewards)
            _put(h, "dones", a.dones)
            models = h.create_group("object_models")
            for name, rows in a.model_rows.items():
                o = d.objects[name.split("_")[0]]
                m = models.create_group(name)
                m.attrs["part_names"] = _json(o.part_names)
                if name.endswith("_perceived"):  # perception's single-view model
                    _put(m, "points", o.perceived.model_points[rows])
                    _put(m, "gt_part", o.perceived.model_gt_part[rows])
                    _put(m, "kind", o.perceived.model_kind[rows])
                else:
                    _put(m, "points", o.points[rows])
                    _put(m, "gt_part", o.gt_part[rows])
                _put(m, "rows", rows)
            total += a.length
        g.attrs["total"] = np.int64(total)
        g.attrs["env_args"] = _json(env_args(data))
        g.attrs["task"] = data.task
        g.attrs["skills"] = _json(data.skills)
        g.attrs["relevance"] = _json(data.relevance)
        g.attrs["point_count"] = np.int64(points)
        g.attrs["point_seed"] = np.int64(seed)
        g.attrs["quaternion_order"] = "xyzw"
        g.attrs["frame"] = "base_link"
        g.attrs["units"] = "m, s, rad"
        g.attrs["source"] = source
        train, valid = split(len(data.demos), valid_share, seed)
        m = f.create_group("mask")
        m.create_dataset("train", data=_names(train))
        if valid:
            m.create_dataset("valid", data=_names(valid))
        for s in sorted({int(d.object_set) for d in data.demos}):
            m.create_dataset(f"object_set_{s}", data=_names(
                [i for i, d in enumerate(data.demos) if int(d.object_set) == s]))
    return keys

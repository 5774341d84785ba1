"""A task file as a LeRobot dataset, format v3.0, written with pyarrow alone (``lerobot`` extra).

Units: metres, seconds, radians; frame: ``base_link``; quaternions **xyzw** (the task file's
wxyz, converted); see :mod:`skillprior.data.export_frames`. Floats are float32, as LeRobot
stores them.

Layout
------
::

    meta/info.json                          codebase_version "v3.0", fps, features, totals,
                                            chunks_size, data_path, video_path null,
                                            robot_type ("pr2", or "unknown" for an imported
                                            robot's), splits {"train": "0:<N>"}
    meta/stats.json                         per feature: min, max, mean, std (population),
                                            count, and the quantiles q01 q10 q50 q90 q99
                                            (exact), over every frame
    meta/tasks.parquet                      task_index, with the task (its name) as the
                                            pandas index, as LeRobot writes it
    meta/episodes/chunk-000/file-000.parquet  one row per demo: episode_index, tasks, length,
                                            data/chunk_index, data/file_index,
                                            dataset_from_index, dataset_to_index,
                                            meta/episodes/*, stats/<feature>/<stat>, and
                                            skillprior/{seed, object_set, arm, segments,
                                            joint_names, objects}
    data/chunk-000/file-000.parquet         one row per frame, every demo in order

Features (one column each; shape [1] is a scalar column, others fixed-size lists):

* ``observation.state`` float32 [J + 7]: joint_pos (J, none where the demos record none; the
  PR2's 8), hand xyz (3), hand quaternion xyzw (4);
* ``observation.<slot>.pose`` float32 [7]: the object's xyz + xyzw;
* ``observation.<slot>.points`` float32 [N, 3]: its resampled cloud in base_link;
* with the head Kinect's records: ``observation.<slot>.tracked_pose`` float32 [7] (perception's
  estimate) and ``observation.<slot>.perceived_points`` float32 [N, 3] (its own model, moved by
  that estimate);
* ``action`` float32 [7]: the next hand pose (xyz + xyzw), absolute;
* ``skill_index`` int64 [1]; ``next.reward`` float32 [1]; ``next.done`` bool [1];
* ``timestamp`` float32 [1] (seconds from the demo's first sample), ``frame_index``,
  ``episode_index``, ``index`` (over the whole dataset), ``task_index`` int64 [1].

``fps`` is the demos' sample rate; LeRobot needs one fixed rate, so a file whose steps differ
from ``1/fps`` by more than 0.1 ms is refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from skillprior.data.demonstration import TaskData
from skillprior.data.export_frames import (
    FrameArrays,
    demo_arrays,
    joint_count,
    joint_names,
    missing_extra,
    object_slots,
)

__all__ = ["CODEBASE_VERSION", "DATA_PATH", "QUANTILES", "features", "fixed_rate",
           "robot_type", "write_lerobot"]

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_FILE_SIZE_IN_MB = 100  # LeRobot's limits per file (when it appends), not the sizes written
VIDEO_FILE_SIZE_IN_MB = 200
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
RATE_TOLERANCE_S = 1e-4
PR2_FIRST_JOINT = "torso_lift_joint"
POSE_NAMES = ["x", "y", "z", "qx", "qy", "qz", "qw"]
_INDEX = {"dtype": "int64", "shape": [1], "names": None}


def fixed_rate(data: TaskData) -> int:
    """The demos' sample rate (Hz); `ValueError` if they have none within 0.1 ms a step."""
    steps = np.concatenate([np.diff(d.time) for d in data.demos])
    if steps.size == 0:
        raise ValueError("every demo has a single sample: no frame rate")
    fps = max(1, round(1.0 / float(np.median(steps))))
    worst = float(np.max(np.abs(steps - 1.0 / fps)))
    if worst > RATE_TOLERANCE_S:
        raise ValueError(f"LeRobot needs one fixed frame rate; the demos' steps differ from "
                         f"1/{fps} s by up to {worst * 1e3:.3f} ms (> 0.1 ms)")
    return fps


def robot_type(data: TaskData) -> str:
    """``"pr2"`` for the simulated PR2's demos (its 8 joints, torso first), else ``"unknown"``
    (an imported robot's)."""
    pr2 = all(len(d.joint_names) == 8 and d.joint_names[0] == PR2_FIRST_JOINT
              for d in data.demos)
    return "pr2" if pr2 else "unknown"


def features(data: TaskData, points: int) -> dict[str, dict]:
    """info.json's ``features`` of the export of ``data``."""
    perceived = bool(data.demos) and data.demos[0].kinect is not None
    out = {"observation.state": {"dtype": "float32", "shape": [joint_count(data) + 7], "names": [
        *joint_names(data), "hand.x", "hand.y", "hand.z", "hand.qx", "hand.qy", "hand.qz",
        "hand.qw"]}}
    for slot in object_slots(data):
        out[f"observation.{slot}.pose"] = {"dtype": "float32", "shape": [7],
                                           "names": POSE_NAMES}
        out[f"observation.{slot}.points"] = {"dtype": "float32", "shape": [points, 3],
                                             "names": ["points", "xyz"]}
        if perceived:
            out[f"observation.{slot}.tracked_pose"] = {"dtype": "float32", "shape": [7],
                                                       "names": POSE_NAMES}
            out[f"observation.{slot}.perceived_points"] = {
                "dtype": "float32", "shape": [points, 3], "names": ["points", "xyz"]}
    out["action"] = {"dtype": "float32", "shape": [7], "names": POSE_NAMES}
    out["skill_index"] = dict(_INDEX)
    out["next.reward"] = {"dtype": "float32", "shape": [1], "names": None}
    out["next.done"] = {"dtype": "bool", "shape": [1], "names": None}
    out["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
    for k in ("frame_index", "episode_index", "index", "task_index"):
        out[k] = dict(_INDEX)
    return out


def _columns(a: FrameArrays, episode: int, start: int) -> dict[str, np.ndarray]:
    """One demo's frames, feature -> (T, *shape) in the feature's dtype."""
    T = a.length
    o = a.obs
    joints = [o["joint_pos"]] if "joint_pos" in o else []
    cols = {"observation.state": np.concatenate(
        [*joints, o["hand_pos"], o["hand_quat"]], axis=1).astype(np.float32)}
    for slot in [k[:-len("_points")] for k in o
                 if k.endswith("_points") and not k.endswith("_perceived_points")]:
        cols[f"observation.{slot}.pose"] = np.concatenate(
            [o[f"{slot}_pos"], o[f"{slot}_quat"]], axis=1).astype(np.float32)
        cols[f"observation.{slot}.points"] = o[f"{slot}_points"].astype(np.float32)
        if f"{slot}_tracked_pos" in o:
            cols[f"observation.{slot}.tracked_pose"] = np.concatenate(
                [o[f"{slot}_tracked_pos"], o[f"{slot}_tracked_quat"]], axis=1).astype(np.float32)
            cols[f"observation.{slot}.perceived_points"] = o[
                f"{slot}_perceived_points"].astype(np.float32)
    cols["action"] = a.actions.astype(np.float32)
    cols["skill_index"] = o["skill_index"].astype(np.int64)
    cols["next.reward"] = a.rewards.astype(np.float32)
    cols["next.done"] = a.dones.astype(bool)
    cols["timestamp"] = a.time.astype(np.float32)
    cols["frame_index"] = np.arange(T, dtype=np.int64)
    cols["episode_index"] = np.full(T, episode, dtype=np.int64)
    cols["index"] = np.arange(start, start + T, dtype=np.int64)
    cols["task_index"] = np.zeros(T, dtype=np.int64)
    return cols


def feature_stats(x: np.ndarray) -> dict[str, np.ndarray]:
    """LeRobot's statistics of one feature's frames ``x`` (T, *shape), over the frame axis;
    a scalar feature's keep a length-1 axis."""
    keep = x.ndim == 1
    v = x.astype(np.float64) if x.dtype != bool else x
    out = {"min": np.min(v, axis=0, keepdims=keep), "max": np.max(v, axis=0, keepdims=keep),
           "mean": np.mean(v, axis=0, keepdims=keep), "std": np.std(v, axis=0, keepdims=keep),
           "count": np.array([len(x)])}
    for q in QUANTILES:
        out[f"q{round(q * 100):02d}"] = np.quantile(
            v.astype(np.float64), q, axis=0, keepdims=keep)
    return out


def _stats_json(stats: dict[str, np.ndarray]) -> dict:
    return {k: np.asarray(v).tolist() for k, v in stats.items()}


def _arrow(pa, x: np.ndarray):
    """A column (T, *shape) as arrow: scalars, or nested fixed-size lists."""
    if x.ndim == 1:
        return pa.array(x)
    arr = pa.array(np.ascontiguousarray(x).reshape(-1))
    for n in reversed(x.shape[1:]):
        arr = pa.FixedSizeListArray.from_arrays(arr, n)
    return arr


def _tasks_table(pa, task: str):
    """meta/tasks.parquet as pandas writes a frame indexed by the task (LeRobot reads it with
    ``pandas.read_parquet``)."""
    table = pa.table({"task_index": pa.array([0], pa.int64()),
                      "__index_level_0__": pa.array([task], pa.string())})
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode",
                            "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": None},
            {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3"}
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})


def write_lerobot(data: TaskData, root: Path, *, points: int = 512, seed: int = 0,
                  valid_share: float = 0.1, progress: bool = True,
                  source: str = "") -> list[str]:
    """Write the LeRobot v3.0 dataset of ``data`` into the new directory ``root``; returns its
    feature names. ``valid_share`` is unused (LeRobot's splits are episode ranges)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as err:
        raise missing_extra("pyarrow", "lerobot") from err
    fps = fixed_rate(data)
    feats = features(data, points)
    root.mkdir()
    frames: dict[str, list[np.ndarray]] = {k: [] for k in feats}
    episodes: list[dict] = []
    start = 0
    for i, d in enumerate(tqdm(data.demos, desc=f"lerobot {data.task}", unit="demo",
                               disable=not progress)):
        cols = _columns(demo_arrays(d, data.skills, points, seed), i, start)
        T = len(cols["index"])
        row = {"episode_index": i, "tasks": [data.task], "length": T,
               "data/chunk_index": 0, "data/file_index": 0,
               "dataset_from_index": start, "dataset_to_index": start + T,
               "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0}
        for k in feats:
            frames[k].append(cols[k])
            for stat, v in feature_stats(cols[k]).items():
                row[f"stats/{k}/{stat}"] = np.asarray(v).tolist()
        row.update({"skillprior/seed": int(d.seed), "skillprior/object_set": int(d.object_set),
                    "skillprior/arm": d.arm,
                    "skillprior/segments": json.dumps({k: list(v)
                                                       for k, v in d.segments.items()}),
                    "skillprior/joint_names": list(d.joint_names),
                    "skillprior/objects": json.dumps({s: d.objects[s].name
                                                      for s in object_slots(data)})})
        episodes.append(row)
        start += T
    columns = {k: np.concatenate(v, axis=0) for k, v in frames.items()}
    data_file = root / DATA_PATH.format(chunk_index=0, file_index=0)
    data_file.parent.mkdir(parents=True)
    pq.write_table(pa.table({k: _arrow(pa, v) for k, v in columns.items()}), data_file)
    (root / EPISODES_PATH).parent.mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(episodes), root / EPISODES_PATH)
    pq.write_table(_tasks_table(pa, data.task), root / "meta" / "tasks.parquet")
    stats = {k: _stats_json(feature_stats(v)) for k, v in columns.items()}
    (root / "meta" / "stats.json").write_text(json.dumps(stats, indent=1) + "\n")
    info = {
        "codebase_version": CODEBASE_VERSION, "robot_type": robot_type(data),
        "total_episodes": len(episodes), "total_frames": start, "total_tasks": 1,
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILE_SIZE_IN_MB,
        "video_files_size_in_mb": VIDEO_FILE_SIZE_IN_MB, "fps": fps,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH, "video_path": None, "features": feats,
        "skillprior": {"task": data.task, "skills": list(data.skills),
                       "relevance": data.relevance, "seed": int(data.seed),
                       "point_count": points, "point_seed": seed, "quaternion_order": "xyzw",
                       "frame": "base_link", "units": "m, s, rad", "source": source}}
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=1) + "\n")
    return list(feats)

"""Tests of the exports to the field's formats (skillprior.data.export*, apps/export).

The robomimic export is read back with robomimic's own ``SequenceDataset`` and file utilities
(the ``robomimic`` extra; the Makefile installs robomimic 0.3.0), the LeRobot export with
pyarrow (the ``lerobot`` extra); every value is checked against the task file, the point clouds
against SciPy's rotations (an independent reference for the transforms).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from app_in_process import run_app
from scipy.spatial.transform import Rotation

from skillprior.data import DatasetError, read_task
from skillprior.data import export_lerobot as lerobot_module
from skillprior.data.export import FORMATS, export_task
from skillprior.data.export_frames import resample_indices, skill_index

POINTS = 64


@pytest.fixture(scope="module")
def task_file(fake_tasks) -> Path:
    """A fake cut task: 6 demos (2 per object set), 3 objects, 120/120/60-point models."""
    return fake_tasks(n_per_set=2, tasks=("cut",)) / "cut.h5"


@pytest.fixture(scope="module")
def task(task_file):
    return read_task(task_file)


@pytest.fixture(scope="module")
def robomimic_file(task_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("robomimic") / "cut.hdf5"
    export_task(task_file, "robomimic", out, points=POINTS, seed=3, progress=False)
    return out


@pytest.fixture(scope="module")
def lerobot_dir(task_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("lerobot") / "cut"
    export_task(task_file, "lerobot", out, points=POINTS, seed=3, progress=False)
    return out


def _pose_xyzw(pos: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    return np.concatenate([pos, quat_wxyz[:, [1, 2, 3, 0]]], axis=1)


def _cloud(track, rows: np.ndarray) -> np.ndarray:
    """(T, N, 3) the model rows moved by the track's poses (SciPy's rotation, xyzw)."""
    R = Rotation.from_quat(track.pose[:, [4, 5, 6, 3]])
    return np.stack([R[t].apply(track.points[rows]) + track.pose[t, :3]
                     for t in range(track.pose.shape[0])])


# ------------------------------------------------------------------------------------------
# the shared arrays


def test_resampling_draws_distinct_rows_or_every_row_then_repeats():
    rng = np.random.default_rng(0)
    rows = resample_indices(100, 30, rng)
    assert rows.shape == (30,) and len(set(rows.tolist())) == 30 and rows.max() < 100
    few = resample_indices(5, 12, np.random.default_rng(0))
    assert few[:5].tolist() == [0, 1, 2, 3, 4] and few.shape == (12,) and few.max() < 5
    assert np.array_equal(resample_indices(100, 30, np.random.default_rng(1)),
                          resample_indices(100, 30, np.random.default_rng(1)))
    with pytest.raises(ValueError, match="0 points"):
        resample_indices(0, 4, rng)


def test_skill_index_gives_a_shared_boundary_sample_to_the_later_skill():
    idx = skill_index({"cut_prep": (0, 3), "cut": (3, 5)}, ["cut_prep", "cut"], 8)
    assert idx.tolist() == [0, 0, 0, 1, 1, 1, -1, -1]


# ------------------------------------------------------------------------------------------
# robomimic


def _sequence_dataset(path: Path, keys: list[str], **kw):
    import robomimic.utils.obs_utils as ObsUtils
    from robomimic.utils.dataset import SequenceDataset

    ObsUtils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": keys}})
    return SequenceDataset(hdf5_path=str(path), obs_keys=keys,
                           dataset_keys=("actions", "rewards", "dones"),
                           hdf5_cache_mode="low_dim", hdf5_use_swmr=False, **kw)


def test_robomimic_reads_the_export_and_its_items_are_the_task_files(robomimic_file, task):
    with h5py.File(robomimic_file, "r") as f:
        keys = [k for k in f["data/demo_0/obs"]]
    assert {"hand_pos", "hand_quat", "joint_pos", "o1_points", "o3_quat",
            "skill_index"} <= set(keys)
    ds = _sequence_dataset(robomimic_file, keys, seq_length=3, frame_stack=2)
    lengths = [d.time.shape[0] for d in task.demos]
    assert len(ds) == sum(lengths) and ds.n_demos == len(task.demos)
    with h5py.File(robomimic_file, "r") as f:
        rows = {s: f[f"data/demo_4/object_models/{s}/rows"][()] for s in ("o1", "o2", "o3")}
    d = task.demos[4]
    t = 10  # demo 4, sample 10: frames t-1 .. t+2 (frame_stack 2, seq_length 3)
    item = ds[sum(lengths[:4]) + t]
    window = slice(t - 1, t + 3)
    assert item["obs"]["hand_pos"].shape == (4, 3)
    assert item["obs"]["o2_points"].shape == (4, POINTS, 3)
    assert item["actions"].shape == (4, 7)
    np.testing.assert_array_equal(item["obs"]["hand_pos"], d.hand_pos[window])
    np.testing.assert_array_equal(item["obs"]["joint_pos"], d.joint_pos[window])
    np.testing.assert_array_equal(item["obs"]["hand_quat"], d.hand_quat[window][:, [1, 2, 3, 0]])
    np.testing.assert_array_equal(item["obs"]["o3_pos"], d.objects["o3"].pose[window, :3])
    for slot in ("o1", "o2", "o3"):
        np.testing.assert_allclose(item["obs"][f"{slot}_points"],
                                   _cloud(d.objects[slot], rows[slot])[window], atol=1e-12)
    np.testing.assert_array_equal(item["next_obs"]["hand_pos"], d.hand_pos[t:t + 4])
    pose = _pose_xyzw(d.hand_pos, d.hand_quat)
    np.testing.assert_allclose(item["actions"], pose[t:t + 4].astype(np.float32))
    last = ds[sum(lengths[:5]) - 1]  # the demo's last sample: the window is padded
    assert last["dones"][1] == 1 and last["rewards"][1] == 1
    assert last["dones"][0] == 0
    expected = skill_index(d.segments, task.skills, lengths[4])
    np.testing.assert_array_equal(item["obs"]["skill_index"], expected[window])


def test_robomimic_metadata_masks_and_attrs(robomimic_file, task):
    # as robomimic's FileUtils.get_env_metadata_from_dataset reads it (FileUtils itself needs
    # robomimic's training dependencies, which the --no-deps install leaves out)
    with h5py.File(robomimic_file, "r") as f:
        env = json.loads(f["data"].attrs["env_args"])
    assert env["env_name"] == "cut" and env["type"] == 2
    assert [x["seed"] for x in env["env_kwargs"]["demos"]] == [d.seed for d in task.demos]
    n = len(task.demos)
    with h5py.File(robomimic_file, "r") as f:
        g = f["data"]
        assert g.attrs["total"] == sum(d.time.shape[0] for d in task.demos)
        assert json.loads(g.attrs["relevance"]) == task.relevance
        assert json.loads(g.attrs["skills"]) == task.skills
        assert g.attrs["quaternion_order"] == "xyzw" and g.attrs["point_count"] == POINTS
        for i, d in enumerate(task.demos):
            h = g[f"demo_{i}"]
            assert h.attrs["num_samples"] == d.time.shape[0]
            assert {k: tuple(v) for k, v in json.loads(h.attrs["segments"]).items()} == \
                d.segments
            assert h["actions"].shape == (d.time.shape[0], 7)
            model = h["object_models/o1"]
            np.testing.assert_array_equal(model["points"][()],
                                          d.objects["o1"].points[model["rows"][()]])
        train = [x.decode() for x in f["mask/train"][()]]
        valid = [x.decode() for x in f["mask/valid"][()]]
        assert f["mask/train"].dtype.kind == "S"
        assert sorted(train + valid) == sorted(f"demo_{i}" for i in range(n))
        assert len(valid) == 1 and not set(train) & set(valid)
        sets = {k: [x.decode() for x in f[f"mask/{k}"][()]] for k in f["mask"]
                if k.startswith("object_set_")}
        assert sets == {f"object_set_{s}": [f"demo_{i}" for i, d in enumerate(task.demos)
                                            if d.object_set == s] for s in (0, 1, 2)}
    ds = _sequence_dataset(robomimic_file, ["hand_pos"], filter_by_attribute="valid")
    assert ds.demos == valid


def test_the_resampling_seed_chooses_the_points_and_the_count_is_fixed(task_file, tmp_path):
    def rows(seed: int, points: int) -> np.ndarray:
        out = tmp_path / f"s{seed}-{points}.hdf5"
        export_task(task_file, "robomimic", out, points=points, seed=seed, progress=False,
                    overwrite=True)
        with h5py.File(out, "r") as f:
            assert f["data/demo_0/obs/o3_points"].shape[1:] == (points, 3)
            return f["data/demo_0/object_models/o1/rows"][()]

    assert np.array_equal(rows(0, 32), rows(0, 32))
    assert not np.array_equal(rows(0, 32), rows(1, 32))
    assert sorted(set(rows(0, 200).tolist())) == list(range(120))  # 120 points: all, repeated


# ------------------------------------------------------------------------------------------
# LeRobot v3.0


def _column(table, key: str, shape: list[int]) -> np.ndarray:
    col = table.column(key).combine_chunks()
    for _ in shape if shape != [1] else []:
        col = col.flatten()
    return col.to_numpy(zero_copy_only=False).reshape(len(table), *(
        shape if shape != [1] else []))


_ARROW = {"float32": "float", "int64": "int64", "bool": "bool"}


def test_lerobot_files_features_and_frames(lerobot_dir, task):
    import pyarrow as pa
    import pyarrow.parquet as pq

    info = json.loads((lerobot_dir / "meta/info.json").read_text())
    total = sum(d.time.shape[0] for d in task.demos)
    assert info["codebase_version"] == "v3.0" and info["video_path"] is None
    assert info["fps"] == 32  # the fake demos' 1/32 s steps
    assert info["total_frames"] == total and info["total_episodes"] == len(task.demos)
    assert info["splits"] == {"train": f"0:{len(task.demos)}"}
    table = pq.read_table(lerobot_dir / info["data_path"].format(chunk_index=0, file_index=0))
    assert len(table) == total
    assert set(table.column_names) == set(info["features"])
    for key, ft in info["features"].items():
        typ = table.schema.field(key).type
        for n in ft["shape"] if ft["shape"] != [1] else []:
            assert pa.types.is_fixed_size_list(typ) and typ.list_size == n, key
            typ = typ.value_type
        assert str(typ) == _ARROW[ft["dtype"]], key
        assert _column(table, key, ft["shape"]).shape == (total, *(
            ft["shape"] if ft["shape"] != [1] else [])), key
    assert info["features"]["observation.o2.points"]["shape"] == [POINTS, 3]
    for k in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert k in info["features"]
    cols = {k: _column(table, k, ft["shape"]) for k, ft in info["features"].items()}
    np.testing.assert_array_equal(cols["index"], np.arange(total))
    start = 0
    for i, d in enumerate(task.demos):
        T = d.time.shape[0]
        sl = slice(start, start + T)
        np.testing.assert_array_equal(cols["episode_index"][sl], i)
        np.testing.assert_array_equal(cols["frame_index"][sl], np.arange(T))
        np.testing.assert_allclose(cols["timestamp"][sl], d.time - d.time[0], atol=1e-5)
        state = np.concatenate([d.joint_pos, _pose_xyzw(d.hand_pos, d.hand_quat)], axis=1)
        np.testing.assert_array_equal(cols["observation.state"][sl], state.astype(np.float32))
        pose = _pose_xyzw(d.hand_pos, d.hand_quat)
        np.testing.assert_array_equal(cols["action"][sl][:-1], pose[1:].astype(np.float32))
        o2 = d.objects["o2"]
        np.testing.assert_array_equal(cols["observation.o2.pose"][sl],
                                      _pose_xyzw(o2.pose[:, :3], o2.pose[:, 3:])
                                      .astype(np.float32))
        assert cols["next.done"][sl].tolist() == [False] * (T - 1) + [True]
        start += T


def test_lerobot_episodes_tasks_and_stats_agree_with_the_data(lerobot_dir, task):
    import pyarrow.parquet as pq

    info = json.loads((lerobot_dir / "meta/info.json").read_text())
    episodes = pq.read_table(lerobot_dir / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    lengths = [d.time.shape[0] for d in task.demos]
    bounds = np.concatenate([[0], np.cumsum(lengths)])
    assert [e["episode_index"] for e in episodes] == list(range(len(task.demos)))
    assert [e["length"] for e in episodes] == lengths
    assert [e["dataset_from_index"] for e in episodes] == bounds[:-1].tolist()
    assert [e["dataset_to_index"] for e in episodes] == bounds[1:].tolist()
    assert all(e["tasks"] == ["cut"] for e in episodes)
    assert [json.loads(e["skillprior/segments"]) for e in episodes] == [
        {k: list(v) for k, v in d.segments.items()} for d in task.demos]
    tasks = pq.read_table(lerobot_dir / "meta/tasks.parquet")
    assert tasks.column("task_index").to_pylist() == [0]
    assert tasks.column("__index_level_0__").to_pylist() == ["cut"]
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == [
        "__index_level_0__"]
    stats = json.loads((lerobot_dir / "meta/stats.json").read_text())
    table = pq.read_table(lerobot_dir / info["data_path"].format(chunk_index=0, file_index=0))
    for key, ft in info["features"].items():
        x = _column(table, key, ft["shape"]).astype(np.float64)
        s = stats[key]
        shape = ft["shape"]
        assert np.asarray(s["mean"]).shape == tuple(shape), key
        np.testing.assert_allclose(s["min"], x.min(axis=0).reshape(shape), err_msg=key)
        np.testing.assert_allclose(s["max"], x.max(axis=0).reshape(shape), err_msg=key)
        np.testing.assert_allclose(s["mean"], x.mean(axis=0).reshape(shape), rtol=1e-9,
                                   atol=1e-9, err_msg=key)
        np.testing.assert_allclose(s["std"], x.std(axis=0).reshape(shape), rtol=1e-9,
                                   atol=1e-9, err_msg=key)
        assert s["count"] == [len(table)]
        assert np.all(np.asarray(s["q01"]) <= np.asarray(s["q99"]))
        # the per-episode statistics pool to the whole: LeRobot aggregates them this way
        n = np.array(lengths, dtype=np.float64).reshape(-1, *[1] * len(shape))
        means = np.array([e[f"stats/{key}/mean"] for e in episodes])
        np.testing.assert_allclose((means * n).sum(0) / n.sum(), s["mean"], rtol=1e-9,
                                   atol=1e-9, err_msg=key)
        mins = np.array([e[f"stats/{key}/min"] for e in episodes])
        np.testing.assert_allclose(mins.min(0), s["min"], err_msg=key)


def test_lerobot_refuses_demos_without_a_fixed_rate(task):
    import copy

    bent = copy.deepcopy(task)
    bent.demos[1].time = bent.demos[1].time * np.linspace(1.0, 1.01, bent.demos[1].time.size)
    with pytest.raises(ValueError, match="one fixed frame rate"):
        lerobot_module.fixed_rate(bent)
    assert lerobot_module.fixed_rate(task) == 32


# ------------------------------------------------------------------------------------------
# atomic output, bad input, the command


def test_an_existing_out_is_refused_unless_overwrite(task_file, tmp_path):
    out = tmp_path / "x.hdf5"
    out.write_bytes(b"keep me")
    with pytest.raises(FileExistsError, match="overwrite=true"):
        export_task(task_file, "robomimic", out, points=8, progress=False)
    assert out.read_bytes() == b"keep me"
    export_task(task_file, "robomimic", out, points=8, progress=False, overwrite=True)
    with h5py.File(out, "r") as f:
        assert f["data/demo_0/obs/o1_points"].shape[1] == 8
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.hdf5"]


@pytest.mark.parametrize("overwrite", [False, True])
def test_a_crash_mid_export_leaves_nothing_half_written(task_file, tmp_path, monkeypatch,
                                                        overwrite):
    out = tmp_path / "ds"
    if overwrite:
        export_task(task_file, "lerobot", out, points=8, progress=False)
        before = (out / "meta/info.json").read_text()

    def crash(*_):
        raise RuntimeError("disk gone")

    monkeypatch.setattr(lerobot_module, "_tasks_table", crash)  # after the frames are written
    with pytest.raises(RuntimeError, match="disk gone"):
        export_task(task_file, "lerobot", out, points=16, progress=False, overwrite=overwrite)
    assert sorted(p.name for p in tmp_path.iterdir()) == (["ds"] if overwrite else [])
    if overwrite:
        assert (out / "meta/info.json").read_text() == before


def test_bad_input_gets_an_error_naming_it(task_file, tmp_path, monkeypatch):
    with pytest.raises(DatasetError, match="no such file"):
        export_task(tmp_path / "nope.h5", "robomimic", tmp_path / "o", progress=False)
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5")
    with pytest.raises(DatasetError, match="not an HDF5 file"):
        export_task(text, "robomimic", tmp_path / "o", progress=False)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    with pytest.raises(DatasetError, match="not a skillprior task file"):
        export_task(other, "lerobot", tmp_path / "o", progress=False)
    with pytest.raises(ValueError, match=r"unknown format 'rlds'.*robomimic, lerobot"):
        export_task(task_file, "rlds", tmp_path / "o", progress=False)
    with pytest.raises(ValueError, match="points"):
        export_task(task_file, "robomimic", tmp_path / "o", points=0, progress=False)
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # as if pyarrow were not installed
    with pytest.raises(ImportError, match=r"skillprior\[lerobot\]"):
        export_task(task_file, "lerobot", tmp_path / "o", progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.h5", "other.h5"]


def test_the_command_writes_and_summarises_and_refuses_bad_input(task_file, tmp_path):
    from skillprior.apps.export import main

    out = tmp_path / "cut_lerobot"
    run = run_app(main, f"data={task_file}", "format=lerobot", f"out={out}", "points=16",
                  "progress=false", f"hydra.run.dir={tmp_path / 'run'}")
    assert f"wrote {out} (lerobot)" in run.out
    assert "demos:  6" in run.out and f"frames: {len(pq_rows(out))}" in run.out
    assert "observation.o1.points" in run.out and "MiB" in run.out
    again = run_app(main, f"data={task_file}", "format=lerobot", f"out={out}",
                    f"hydra.run.dir={tmp_path / 'run'}", check=False)
    assert isinstance(again.error, SystemExit) and again.error.code == 2
    assert "skillprior-export: error:" in again.err and "exists" in again.err
    bad = run_app(main, f"data={tmp_path / 'missing.h5'}", "format=robomimic",
                  f"out={tmp_path / 'x.hdf5'}", f"hydra.run.dir={tmp_path / 'run'}", check=False)
    assert bad.error.code == 2 and "no such file" in bad.err
    assert set(FORMATS) == {"robomimic", "lerobot"}


def pq_rows(root: Path) -> list:
    import pyarrow.parquet as pq

    return pq.read_table(root / "data/chunk-000/file-000.parquet").column("index").to_pylist()


def test_the_docs_examples_run(task_file, tmp_path, monkeypatch, capsys):
    """docs/formats.md's Python blocks, on exports of the fake cut file (512 points)."""
    import re

    text = (Path(__file__).resolve().parents[1] / "docs" / "formats.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 2
    export_task(task_file, "robomimic", tmp_path / "cut_robomimic.hdf5", progress=False)
    export_task(task_file, "lerobot", tmp_path / "cut_lerobot", progress=False)
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], "formats.md robomimic", "exec"), {})
    assert "(11, 512, 3) (11, 7)" in capsys.readouterr().out
    exec(compile(blocks[1], "formats.md lerobot", "exec"), {})
    out = capsys.readouterr().out
    lengths = read_task(task_file).demos[0].time.shape[0]
    assert out.split(" (")[0] == "32" and f"({lengths}, 512, 3)" in out
    assert "fixed_size_list" in out and "float>[7]" in out


@pytest.mark.slow
def test_a_generated_file_exports_the_head_kinects_tracks_and_models(rendered_task, tmp_path):
    """A demonstration rendered in SAPIEN and perceived (30 Hz, tracked poses, single-view
    models): the exports carry perception's view beside the truth."""
    path = rendered_task("tilt", seed=5, n_per_set=1, object_sets=[0], perceive=True)
    data = read_task(path)
    d = data.demos[0]
    out = tmp_path / "tilt.hdf5"
    export_task(path, "robomimic", out, points=32, progress=False)
    keys = ["hand_pos", "o1_tracked_pos", "o1_tracked_quat", "o2_perceived_points"]
    ds = _sequence_dataset(out, keys, seq_length=2)
    seen = d.objects["o2"].perceived
    with h5py.File(out, "r") as f:
        rows = f["data/demo_0/object_models/o2_perceived/rows"][()]
        np.testing.assert_array_equal(f["data/demo_0/object_models/o2_perceived/kind"][()],
                                      seen.model_kind[rows])
    t = 5
    item = ds[t]
    np.testing.assert_array_equal(item["obs"]["o1_tracked_pos"],
                                  d.objects["o1"].perceived.pose[t:t + 2, :3])
    np.testing.assert_array_equal(item["obs"]["o1_tracked_quat"],
                                  d.objects["o1"].perceived.pose[t:t + 2, [4, 5, 6, 3]])
    R = Rotation.from_quat(seen.pose[t, [4, 5, 6, 3]])
    np.testing.assert_allclose(item["obs"]["o2_perceived_points"][0],
                               R.apply(seen.model_points[rows]) + seen.pose[t, :3], atol=1e-12)
    root = tmp_path / "tilt_lerobot"
    export_task(path, "lerobot", root, points=32, progress=False)
    info = json.loads((root / "meta/info.json").read_text())
    assert info["fps"] == 30 and info["total_frames"] == d.time.shape[0]
    assert info["features"]["observation.o2.perceived_points"]["shape"] == [32, 3]
    assert info["features"]["observation.o1.tracked_pose"]["shape"] == [7]


def _imported(joints: list[int]):
    """A task of another robot through the arrays API: one demo per entry, with that many
    joints, at 30 Hz; a box with a 20-point model and a frame without one."""
    from skillprior.data import DemoArrays, ObjectArrays, ObjectModel, task_from_arrays

    rng = np.random.default_rng(0)
    demos = []
    for i, J in enumerate(joints):
        t = np.arange(45) / 30.0
        box = np.array([0.5, 0.1 * i, 0.7]) + t[:, None] * [0.05, 0, 0]
        demos.append(DemoArrays(
            time=t, hand_pos=box + np.array([-0.05, 0, 0.1]),
            hand_quat=np.tile([0, 0, 0, 1.0], (45, 1)),
            objects=[ObjectArrays("box", box, [0, 0, 0.6, 0.8],
                                  ObjectModel(rng.uniform(-0.03, 0.03, (20, 3)))),
                     ObjectArrays("goal", [0.7, 0, 0.7], [0, 0, 0, 1.0])],
            segments={"push": (0, 44)}, joints=rng.normal(size=(45, J)) if J else None,
            joint_names=[f"arm_{j}" for j in range(J)], seed=i))
    return task_from_arrays("push_box", ["push"], demos, quat_order="xyzw")


def test_another_robots_demos_export_with_their_joints_or_none(tmp_path):
    import pyarrow.parquet as pq

    for J in (0, 2):
        data = _imported([J, J])
        out = tmp_path / f"j{J}.hdf5"
        export_task(data, "robomimic", out, points=8, progress=False)
        with h5py.File(out, "r") as f:
            obs = f["data/demo_1/obs"]
            assert ("joint_pos" in obs) == (J > 0)
            if J:
                np.testing.assert_array_equal(obs["joint_pos"][()], data.demos[1].joint_pos)
            assert obs["o2_points"].shape == (45, 8, 3)  # a frame without a model: its origin
            np.testing.assert_allclose(obs["o2_points"][()][:, 0], [[0.7, 0, 0.7]] * 45)
        root = tmp_path / f"j{J}"
        export_task(data, "lerobot", root, points=8, progress=False)
        info = json.loads((root / "meta/info.json").read_text())
        state = info["features"]["observation.state"]
        assert state["shape"] == [J + 7] and state["names"][:J] == [f"arm_{j}" for j in range(J)]
        assert info["robot_type"] == "unknown" and info["fps"] == 30
        table = pq.read_table(root / "data/chunk-000/file-000.parquet")
        assert table.schema.field("observation.state").type.list_size == J + 7
    with pytest.raises(ValueError, match=r"different numbers of joints \(\[0, 2\]\)"):
        export_task(_imported([0, 2]), "robomimic", tmp_path / "mixed.hdf5", progress=False)
    assert not (tmp_path / "mixed.hdf5").exists()

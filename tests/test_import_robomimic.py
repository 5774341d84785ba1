"""Import from robomimic-style HDF5 (skillprior.data.robomimic, skillprior-import), and the
whole way of a lab's own demonstrations: import, part extraction, training, export.

The source files are written by tests/robomimic_writer.py with h5py and numpy alone.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import h5py
import numpy as np
import pytest
from app_in_process import run_app
from robomimic_writer import MAPPING, write_push_example

from skillprior.data import DatasetError, read_task
from skillprior.data.importers import IMPORTERS, import_demos
from skillprior.data.robomimic import import_robomimic


@pytest.fixture
def example(tmp_path: Path) -> tuple[Path, Path]:
    return write_push_example(tmp_path)


def _mapping(path: Path, old: str, new: str) -> Path:
    assert old in MAPPING
    path.write_text(MAPPING.replace(old, new))
    return path


def test_import_reads_every_demo_through_the_mapping(example):
    src, mapping = example
    out = src.parent / "push_box.h5"
    summary = import_robomimic(src, mapping, out)
    assert summary["demos"] == 5 and summary["task"] == "push_box"
    assert summary["objects"] == {"o1": "pusher", "o2": "box", "o3": "pad"}
    assert summary["not_read"] == ["actions", "dones", "rewards"]
    task = read_task(out)
    assert task.skills == ["push_to_target"] and len(task.demos) == 5
    assert task.attrs["import"]["env_args"]["env_name"] == "PushBox"
    with h5py.File(src) as f:
        for i, demo in enumerate(task.demos):
            obs = f[f"data/demo_{i}/obs"]
            T = len(obs["robot0_eef_pos"])
            # 20 Hz resampled onto t0 + k / 30, k = 0 .. ceil(duration * 30): exactly 30 Hz,
            # the last sample at or less than a step past the recording's end
            duration = (T - 1) / 20.0
            assert len(demo.time) == int(np.ceil(duration * 30 - 1e-9)) + 1
            assert np.allclose(np.diff(demo.time), 1 / 30, rtol=0, atol=1e-12)
            assert duration - 1e-9 <= demo.time[-1] - demo.time[0] < duration + 1 / 30
            assert np.array_equal(demo.hand_pos[[0, -1]], obs["robot0_eef_pos"][[0, -1]])
            assert demo.segments == {"push_to_target": (0, len(demo.time) - 1)}
            assert demo.joint_pos.shape == (len(demo.time), 7)
            assert demo.joint_names == [f"joint_{j}" for j in range(7)]
            # xyzw (0, 0, s, c) -> wxyz (c, 0, 0, s)
            q = obs["pad_quat"][0]
            assert np.allclose(demo.objects["o3"].pose[0, 3:], [q[3], q[0], q[1], q[2]])
            # the box's cloud came in the base frame at the first sample: now in its own frame
            box = obs["box_cloud"][()] - obs["box_pose"][0, :3]
            assert np.allclose(demo.objects["o2"].points, box, atol=1e-12)
            labels = obs["box_cloud_labels"][()]
            assert np.array_equal(demo.objects["o2"].gt_part, labels)
            assert demo.objects["o2"].part_names == ["back_face"]
            assert np.array_equal(demo.objects["o1"].points, obs["pusher_cloud"][()])
    pad = task.demos[0].objects["o3"].points  # sampled on the OBJ mesh: a 12 x 12 x 0.5 cm box
    assert pad.shape == (2048, 3)
    assert np.allclose(pad.min(0), [-0.06, -0.06, 0.0], atol=2e-3)
    assert np.allclose(pad.max(0), [0.06, 0.06, 0.005], atol=2e-3)


def test_missing_optional_groups_and_env_args_are_accepted(example):
    src, mapping = example
    with h5py.File(src, "r+") as f:
        del f["data"].attrs["env_args"]
        for n in f["data"]:
            for k in ("actions", "rewards", "dones"):
                del f[f"data/{n}/{k}"]
    summary = import_robomimic(src, mapping, src.parent / "t.h5")
    assert summary["not_read"] == [] and "env_args" not in read_task(
        src.parent / "t.h5").attrs["import"]


def _drop_key(src: Path) -> None:
    with h5py.File(src, "r+") as f:
        del f["data/demo_3/obs/robot0_eef_pos"]


def _nan_pose(src: Path) -> None:
    with h5py.File(src, "r+") as f:
        f["data/demo_2/obs/box_pose"][4, 1] = np.nan


def _zero_quat(src: Path) -> None:
    with h5py.File(src, "r+") as f:
        f["data/demo_1/obs/robot0_eef_quat"][7] = 0.0


def _stamps_back(src: Path) -> None:
    with h5py.File(src, "r+") as f:
        for n in f["data"]:
            T = len(f[f"data/{n}/obs/robot0_eef_pos"])
            t = np.arange(T) / 20.0
            if n == "demo_4":
                t[11] = t[9]
            f[f"data/{n}/obs/timestamp"] = t


def _long_segment(src: Path) -> None:
    with h5py.File(src, "r+") as f:
        for n in f["data"]:
            T = len(f[f"data/{n}/obs/robot0_eef_pos"])
            end = T + 5 if n == "demo_0" else T - 1
            f[f"data/{n}"].attrs["segments"] = json.dumps({"push_to_target": [0, end]})


BAD = {  # case -> (spoil the source, mapping change, what the error says)
    "missing_key": (_drop_key, None, "data/demo_3: obs/robot0_eef_pos is missing (mapping "
                                     "entry 'hand.position')"),
    "nan_in_pose": (_nan_pose, None, "data/demo_2 object o2 (box) position has 1 non-finite "
                                     "values (first nan at index (4, 1))"),
    "quat_norm_0": (_zero_quat, None, "data/demo_1 hand_quat has 1 quaternions of norm 0 "
                                      "(first at row 7)"),
    "time_not_increasing": (_stamps_back, ("time: {fps: 20}", "time: {timestamps: timestamp}"),
                            "data/demo_4 time is not increasing: time[11] = 0.45 <= time[10] = "
                            "0.5"),
    "demo_shorter_than_segment": (_long_segment, ("segments: {whole: push_to_target}",
                                                  "segments: {attr: segments}"),
                                  "data/demo_0 segments segment 'push_to_target' = (0, "),
    "key_named_twice": (None, ("position: pad_pos", "position: pusher_pos"),
                        "mapping names key 'pusher_pos' twice: 'objects[0].position' and "
                        "'objects[2].position'"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_named_and_nothing_is_written(example, case: str):
    src, mapping = example
    spoil, change, message = BAD[case]
    if spoil is not None:
        spoil(src)
    if change is not None:
        mapping = _mapping(mapping, *change)
    out = src.parent / "out" / "task.h5"
    with pytest.raises(DatasetError) as err:
        import_robomimic(src, mapping, out)
    assert message in str(err.value)
    assert not out.parent.exists() or list(out.parent.iterdir()) == []


def test_segments_from_per_sample_skill_indices(example):
    src, mapping = example
    with h5py.File(src, "r+") as f:
        for n in f["data"]:
            T = len(f[f"data/{n}/obs/robot0_eef_pos"])
            f[f"data/{n}/obs/skill"] = np.r_[np.zeros(T // 2, int), np.ones(T - T // 2, int)]
    mapping = _mapping(mapping, "skills: [push_to_target]", "skills: [approach, push]")
    text = mapping.read_text().replace("segments: {whole: push_to_target}",
                                       "segments: {key: skill}")
    text = text[:text.index("relevance:")]
    mapping.write_text(text)
    task = read_task(import_robomimic(src, mapping, src.parent / "two.h5")["out"])
    with h5py.File(src) as f:
        T = len(f["data/demo_0/obs/robot0_eef_pos"])
    first_push, last_approach = (T // 2) / 20.0, (T // 2 - 1) / 20.0  # seconds
    d = task.demos[0]
    s, e = d.segments["approach"], d.segments["push"]
    assert s[0] == 0 and e[1] == len(d.time) - 1
    assert abs(d.time[s[1]] - last_approach) <= 1 / 60 + 1e-9  # the nearest 30 Hz samples
    assert abs(d.time[e[0]] - first_push) <= 1 / 60 + 1e-9


def test_formats_offered_are_those_that_work():
    assert sorted(IMPORTERS) == ["robomimic"]
    with pytest.raises(ValueError, match=r"format='lerobot': the importable formats are "
                                         r"\['robomimic'\]"):
        import_demos("lerobot", "x", "y")


def test_the_command_imports_and_reports(example, monkeypatch):
    import skillprior.apps.import_demos as app

    src, _ = example
    monkeypatch.chdir(src.parent)
    monkeypatch.setenv("SKILLPRIOR_ROOT", str(src.parent))
    run = run_app(app.main, "src=demos.hdf5", "format=robomimic", "mapping=mapping.yaml",
                  "out=data/push_box.h5", "progress=false")
    summary = run.last_json()
    assert summary["out"] == str(src.parent / "data" / "push_box.h5")
    assert "read 5 demos (" in run.out and read_task(summary["out"]).task == "push_box"


@pytest.mark.slow
def test_own_demonstrations_from_import_to_an_exported_skill(example, monkeypatch):
    """Import, extract parts (no simulator truth: only the box's labelled back face to score),
    train with the uniform prior (no pool) and with the meta prior learned on fake tasks, and
    load the exported program without skillprior."""
    import torch

    import skillprior.apps.evaluate as evaluate_app
    import skillprior.apps.import_demos as import_app
    import skillprior.apps.train as train_app
    from skillprior.sim.fake import write_fake_tasks

    src, mapping = example
    root = src.parent
    monkeypatch.chdir(root)
    monkeypatch.setenv("SKILLPRIOR_ROOT", str(root))
    monkeypatch.setenv("SKILLPRIOR_CACHE_DIR", str(root / "cache"))
    monkeypatch.setenv("SKILLPRIOR_PART_WORKERS", "1")
    out = run_app(import_app.main, f"src={src}", f"mapping={mapping}", "out=push_box.h5",
                  "progress=false").last_json()["out"]
    ev = run_app(evaluate_app.main, f"data={out}").last_json()
    box = ev["tasks"]["push_box"]["per_object"]["o2"]
    assert ev["per_task"]["push_box"]["scored_objects"] == 5  # the box, in each demo
    assert box["mean_part_iou"] > 0.3
    write_fake_tasks(root / "fake", n_per_set=2)
    for args in (("prior=uniform", "prior.c=0.2", "parts=extracted"),
                 ("prior=meta", f"pool_dir={root / 'fake'}", "parts=oracle")):
        res = run_app(train_app.main, f"data={out}", *args, "progress=false").last_json()
        skill = Path(res["skills"]["push_to_target"])
        program = torch.export.load(skill.with_name("skill.pt2"))
        assert program is not None and skill.is_file()
        prior = args[0].split("=")[1]
        assert res[prior]["train_rmse_cm"] < 3.0
    # the imported file, exported to the field's formats, read back by their own readers
    import pyarrow.parquet as pq
    import robomimic.utils.obs_utils as ObsUtils
    from robomimic.utils.dataset import SequenceDataset

    from skillprior.data import read_task
    from skillprior.data.export import export_task

    data = read_task(out)
    lengths = [d.time.shape[0] for d in data.demos]
    export_task(out, "robomimic", root / "push_box_robomimic.hdf5", progress=False)
    keys = ["hand_pos", "o2_points"]
    ObsUtils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": keys}})
    ds = SequenceDataset(hdf5_path=str(root / "push_box_robomimic.hdf5"), obs_keys=keys,
                         dataset_keys=("actions",), seq_length=3, hdf5_cache_mode="low_dim",
                         hdf5_use_swmr=False)
    assert len(ds) == sum(lengths) and ds.n_demos == len(data.demos)
    item = ds[lengths[0] + 5]  # demo 1, samples 5 .. 7
    np.testing.assert_allclose(item["obs"]["hand_pos"], data.demos[1].hand_pos[5:8])
    assert item["obs"]["o2_points"].shape == (3, 512, 3) and item["actions"].shape == (3, 7)
    export_task(out, "lerobot", root / "push_box_lerobot", progress=False)
    info = json.loads((root / "push_box_lerobot" / "meta" / "info.json").read_text())
    table = pq.read_table(root / "push_box_lerobot" / "data" / "chunk-000" / "file-000.parquet")
    assert len(table) == info["total_frames"] == sum(lengths)
    assert info["total_episodes"] == len(data.demos)
    assert set(info["features"]) <= set(table.column_names)


MAPPING_ERRORS = {
    "typo": (("quat_order: xyzw", "quat_order: xyzw\nskils: [a]"),
             "mapping has unknown entries ['skils'] and lacks []"),
    "no_time": (("time: {fps: 20}\n", ""), "mapping has unknown entries [] and lacks ['time']"),
    "both_time_bases": (("time: {fps: 20}", "time: {fps: 20, timestamps: t}"),
                        "'time' needs exactly one of 'timestamps' (a key) and 'fps'"),
    "order": (("quat_order: xyzw", "quat_order: xyz"),
              "'quat_order' is 'xyz', expected one of ('wxyz', 'xyzw')"),
    "unit_without_attr": (("segments: {whole: push_to_target}",
                           "segments: {whole: push_to_target, unit: seconds}"),
                          "'segments.unit' is 'seconds': it goes with 'segments.attr'"),
    "object_without_pose": (("pose: box_pose, ", ""),
                            "'objects[1]' needs 'pose' (T, 7) or both 'position' and "
                            "'orientation'"),
}


@pytest.mark.parametrize("case", sorted(MAPPING_ERRORS))
def test_a_bad_mapping_is_named_before_anything_is_read(example, case: str):
    src, mapping = example
    change, message = MAPPING_ERRORS[case]
    with pytest.raises(DatasetError, match=re.escape(message)):
        import_robomimic(src, _mapping(mapping, *change), src.parent / "t.h5")
    assert not (src.parent / "t.h5").exists()


def test_segments_from_an_attribute_in_seconds(example):
    src, mapping = example
    with h5py.File(src, "r+") as f:
        for n in f["data"]:
            f[f"data/{n}"].attrs["segments"] = json.dumps({"push_to_target": [0.5, 1.5]})
    mapping = _mapping(mapping, "segments: {whole: push_to_target}",
                       "segments: {attr: segments, unit: seconds}")
    task = read_task(import_robomimic(src, mapping, src.parent / "s.h5")["out"])
    for d in task.demos:
        s, e = d.segments["push_to_target"]
        assert abs(d.time[s] - 0.5) <= 1 / 60 and abs(d.time[e] - 1.5) <= 1 / 60

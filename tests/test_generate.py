"""The dataset generator: seeds, output paths, the Hydra app end to end (in this process, and
once as ``python -m`` in its own).

The tests that only read a rendered file take conftest's ``rendered_task`` (tilt, seed 5, object
set 0, one demo; without the head Kinect's perception unless the test reads it); those of the
generation itself (the same seed gives the same file, two jobs, a full-size task) generate.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from app_in_process import run_app
from hydra import compose, initialize_config_dir

from skillprior.apps.generate import main as generate_main
from skillprior.apps.generate import perceive
from skillprior.data import read_task, write_task
from skillprior.sim.tasks import TASK_NAMES
from skillprior.sim.teach.demonstrator import DemonstratorConfig
from skillprior.sim.teach.generate import demo_seed, generate_task, task_paths, write_tasks

ROOT = Path(__file__).resolve().parents[1]
PLAIN = DemonstratorConfig(perceive=False)
TILT5 = {"seed": 5, "n_per_set": 1, "object_sets": [0]}
"""The rendered file the tests share: ``rendered_task("tilt", **TILT5)``."""
TILT5_APP = ["task=tilt", "seed=5", "sim.n_per_set=1", "sim.object_sets=[0]",
             "sim.demonstrator.perceive=false", "progress=false"]
"""The generate app's arguments for that file."""


def _contents(path: Path) -> dict:
    """Every dataset and attribute of an HDF5 file (package versions left out)."""
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            for k, v in obj.attrs.items():
                if k != "package_versions":
                    out[f"{name}@{k}"] = v
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()]
        f.visititems(visit)
        for k, v in f["data"].attrs.items():
            if k != "package_versions":
                out[f"data@{k}"] = v
    return out


def _assert_same(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for k in a:
        if isinstance(a[k], np.ndarray):
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        else:
            assert a[k] == b[k], k


def test_demo_seeds_differ_and_repeat():
    seeds = {demo_seed(0, t, k, i) for t in TASK_NAMES for k in range(3) for i in range(5)}
    assert len(seeds) == 6 * 3 * 5
    assert demo_seed(3, "cut", 1, 2) == demo_seed(3, "cut", 1, 2) != demo_seed(4, "cut", 1, 2)
    assert all(0 <= s < 2**63 for s in seeds)


def test_output_paths():
    assert task_paths(["pour"], None) == [("pour", Path("outputs/data/pour.h5"))]
    assert task_paths(["pour"], "x/p.h5") == [("pour", Path("x/p.h5"))]
    both = [("cut", Path("d/cut.h5")), ("tilt", Path("d/tilt.h5"))]
    assert task_paths(["cut", "tilt"], "d") == both
    with pytest.raises(ValueError, match="directory"):
        task_paths(["cut", "tilt"], "d/both.h5")
    with pytest.raises(ValueError, match="unknown task"):
        write_tasks("stack", out="d")


def test_task_group_composes():
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        one = compose(config_name="generate", overrides=["task=pour", "seed=3"])
        every = compose(config_name="generate", overrides=["task=all"])
    assert list(one.task.tasks) == ["pour"] and one.seed == 3
    assert list(every.task.tasks) == list(TASK_NAMES)


def test_the_simulated_demos_are_perceived_truth_free_by_default():
    """The generate app, the main job, ``perceive`` and ``PerceptionConfig`` all default to
    what a real robot can do; ``perception_truth=true`` asks for the truth-assisted mode."""
    import inspect

    from skillprior.perception.head_kinect import PerceptionConfig

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        gen = compose(config_name="generate")
        job = compose(config_name="pipeline")
        truth = compose(config_name="generate", overrides=["perception_truth=true"])
    assert gen.perception_truth is False and job.perception_truth is False
    assert truth.perception_truth is True
    assert inspect.signature(perceive).parameters["use_truth"].default is False
    assert PerceptionConfig().use_truth is False


def test_same_seed_same_file(rendered_task, tmp_path):
    """Every dataset and attribute, the head Kinect's frames, models and tracks included (that
    another seed gives other demos: the main job's test below, which generates seed 6)."""
    first = rendered_task("tilt", **TILT5, perceive=True)
    again = generate_task("tilt", **TILT5, progress=False, perception=perceive)
    second = write_task(tmp_path / "tilt.h5", again)
    _assert_same(_contents(first), _contents(second))


def test_made_with_compares_the_seed_and_the_sim_settings(rendered_task):
    from skillprior.sim.fake import fake_task
    from skillprior.sim.teach.generate import made_with, sim_settings, simulated

    data = read_task(rendered_task("tilt", **TILT5))  # as the pipeline sees a file on disk
    assert simulated(data) and not simulated(fake_task("tilt", n_per_set=1, n_sets=1))
    plain = {"perceive": False}
    same = sim_settings({"n_per_set": 1, "object_sets": [0], "demonstrator": plain})
    assert made_with(data, 5, same)
    assert not made_with(data, 6, same)
    assert not made_with(data, 5, sim_settings({"n_per_set": 2, "object_sets": [0],
                                                "demonstrator": plain}))
    assert not made_with(data, 5, sim_settings({"n_per_set": 1,  # all three object sets
                                                "demonstrator": plain}))
    assert not made_with(data, 5, sim_settings({"n_per_set": 1, "object_sets": [0]}))  # Kinect on
    assert not made_with(data, 5, sim_settings({"n_per_set": 1, "object_sets": [0],
                                                "demonstrator": {**plain, "wobble_sd": 0.0}}))
    for bad, match in (({"n_per_set": 0}, "n_per_set must be an integer >= 1"),
                       ({"object_sets": [7]}, "distinct indices in 0..2"),
                       ({"object_sets": [0, 0]}, "distinct indices")):
        with pytest.raises(ValueError, match=match):
            generate_task("tilt", **bad, progress=False)
    with pytest.raises(ValueError, match="unknown sim settings \\['n_demos'\\]"):
        sim_settings({"n_demos": 3})


def test_a_file_perceived_in_the_other_mode_is_not_made_with_it(rendered_task):
    """The default perception is truth-free; a file perceived with the simulator's truth (or
    from before the mode was recorded, which was perceived with it) is not the main job's."""
    import copy

    from skillprior.sim.teach.generate import made_with, sim_settings

    data = read_task(rendered_task("tilt", **TILT5, perceive=True))
    assert all(d.kinect.settings["use_truth"] is False for d in data.demos)
    settings = sim_settings({"n_per_set": 1, "object_sets": [0]})
    assert made_with(data, 5, settings) and made_with(data, 5, settings, use_truth=False)
    assert not made_with(data, 5, settings, use_truth=True)
    older = copy.deepcopy(data)
    del older.demos[0].kinect.settings["use_truth"]
    assert made_with(older, 5, settings, use_truth=True)
    assert not made_with(older, 5, settings, use_truth=False)


def test_the_main_job_reuses_matching_files_and_regenerates_the_others(rendered_task, tmp_path):
    import shutil

    from skillprior.apps.pipeline import ensure_task_files

    path = tmp_path / "tilt.h5"
    seed5 = read_task(shutil.copy(rendered_task("tilt", **TILT5), path))
    sim = {"n_per_set": 1, "object_sets": [0], "demonstrator": {"perceive": False}}
    stamp = path.stat().st_mtime_ns
    assert ensure_task_files(tmp_path, 5, ["tilt"], sim, progress=False) == {"tilt": path}
    assert path.stat().st_mtime_ns == stamp  # same seed and settings: reused
    ensure_task_files(tmp_path, 6, ["tilt"], sim, progress=False)
    seed6 = read_task(path)  # another seed: generated anew, other demos
    assert seed6.seed == 6
    assert not np.array_equal(seed6.demos[0].hand_pos[:5], seed5.demos[0].hand_pos[:5])
    path.write_bytes(b"not a task file")
    ensure_task_files(tmp_path, 5, ["tilt"], sim, progress=False)
    assert read_task(path).seed == 5  # an invalid file is kept aside, not overwritten
    assert (tmp_path / "tilt.invalid.h5").read_bytes() == b"not a task file"


def test_app_writes_the_library_file(rendered_task, tmp_path):
    """The Hydra app (run in this process) writes the library call's file and its log."""
    out = tmp_path / "app" / "tilt.h5"
    run = run_app(generate_main, *TILT5_APP, f"out={out}", f"hydra.run.dir={tmp_path / 'run'}")
    assert str(out) in run.out.splitlines()
    data = read_task(out)
    assert data.task == "tilt" and len(data.demos) == 1 and data.seed == 5
    assert (tmp_path / "run" / "generate.log").exists()
    _assert_same(_contents(rendered_task("tilt", **TILT5)), _contents(out))


@pytest.mark.slow
def test_cli_end_to_end(rendered_task, tmp_path):
    """``python -m skillprior.apps.generate`` in its own process writes the same file."""
    out = tmp_path / "cli" / "tilt.h5"
    cmd = [sys.executable, "-m", "skillprior.apps.generate", *TILT5_APP, f"out={out}",
           f"hydra.run.dir={tmp_path / 'run'}"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    res = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    assert str(out) in res.stdout.splitlines()
    assert (tmp_path / "run" / "generate.log").exists()
    _assert_same(_contents(rendered_task("tilt", **TILT5)), _contents(out))


@pytest.mark.slow
def test_one_task_full_size(tmp_path):
    """A task's 15 demonstrations (3 object sets × 5), as ``make`` generates them."""
    (path,) = write_tasks("place", seed=0, out=tmp_path / "place.h5", config=PLAIN,
                          progress=False)
    data = read_task(path)
    assert len(data.demos) == 15
    assert sorted({d.object_set for d in data.demos}) == [0, 1, 2]
    assert len({d.seed for d in data.demos}) == 15


def test_the_table_is_recorded_as_the_environment(rendered_task):
    """attrs["environment"]: the table box in base_link, its top at the task's table height."""
    table = read_task(rendered_task("tilt", **TILT5)).attrs["environment"]["table"]
    assert table["shape"] == "box" and table["frame"] == "base_link"
    assert table["centre"][2] + table["size"][2] / 2 == pytest.approx(0.65)
    assert "+z" in table["faces"] and "-z" not in table["faces"]


# --- bad input (issue 13) ------------------------------------------------------------------


@pytest.mark.parametrize("seed", [None, -1, 1.5, "3", True])
def test_a_bad_seed_is_an_error_naming_seed(seed):
    with pytest.raises(ValueError, match=r"^seed must be an integer >= 0, got"):
        demo_seed(seed, "cut", 0, 0)
    with pytest.raises(ValueError, match=r"^seed must be an integer >= 0"):
        generate_task("tilt", seed, n_per_set=1, progress=False)
    assert demo_seed(np.int64(3), "cut", 1, 2) == demo_seed(3, "cut", 1, 2)


def test_demo_seed_names_its_other_arguments():
    with pytest.raises(ValueError, match=r"^task must be a task's name"):
        demo_seed(0, "", 0, 0)
    with pytest.raises(ValueError, match=r"^object_set must be an integer >= 0"):
        demo_seed(0, "cut", -1, 0)
    with pytest.raises(ValueError, match=r"^index must be an integer >= 0"):
        demo_seed(0, "cut", 0, 0.5)


def test_an_unwritable_out_fails_before_any_demo_is_generated(tmp_path, monkeypatch):
    import skillprior.sim.teach.generate as gen

    calls = []

    def fake_generate(name, seed, **kwargs):  # would take minutes; must not even start
        calls.append(name)
        raise AssertionError("generate_task ran before the output was checked")

    monkeypatch.setattr(gen, "generate_task", fake_generate)
    blocker = tmp_path / "blocker"
    blocker.write_text("a file where the output directory should be")
    with pytest.raises(OSError, match=r"^.*out: cannot write .*blocker/tilt\.h5"):
        write_tasks("tilt", out=blocker / "tilt.h5")
    with pytest.raises(OSError, match=r"out: cannot write .*blocker/sub/tilt\.h5"):
        write_tasks(["tilt", "cut"], out=blocker / "sub")
    (tmp_path / "adir.h5").mkdir()
    with pytest.raises(IsADirectoryError, match=r"out: .*adir\.h5 is a directory"):
        write_tasks("tilt", out=tmp_path / "adir.h5")
    with pytest.raises(ValueError, match=r"^seed must be"):
        write_tasks("tilt", seed=-1, out=tmp_path / "ok.h5")
    assert calls == []
    # a writable out reaches the generator, and the probe leaves nothing behind
    with pytest.raises(AssertionError, match="generate_task ran"):
        write_tasks("tilt", out=tmp_path / "new" / "tilt.h5")
    assert calls == ["tilt"] and list((tmp_path / "new").iterdir()) == []


def test_sim_settings_name_bad_values():
    from skillprior.sim.teach.generate import sim_settings

    assert sim_settings({"n_per_set": 2})["n_per_set"] == 2
    for bad in (2.5, "2", 0, None):
        with pytest.raises(ValueError, match=r"^sim.n_per_set must be an integer >= 1"):
            sim_settings({"n_per_set": bad})
    with pytest.raises(ValueError, match=r"^sim.object_sets must be a list of integers"):
        sim_settings({"object_sets": ["a"]})


def test_cli_rejects_a_bad_seed_naming_it(tmp_path):
    """The app (run in this process) raises the seed's error before it writes anything."""
    run = run_app(generate_main, "task=tilt", "seed=-1", f"out={tmp_path / 'tilt.h5'}",
                  "progress=false", f"hydra.run.dir={tmp_path / 'run'}", check=False)
    assert isinstance(run.error, ValueError)
    assert str(run.error) == "seed must be an integer >= 0, got -1"
    assert not (tmp_path / "tilt.h5").exists()


def test_a_misspelt_perception_flag_is_refused_not_read_as_true(tmp_path):
    """``perception_truth=flase`` reaches the app as a string, which ``bool`` would read as
    true: the generate app and the main job's file stage name the flag instead, before
    anything is written."""
    from skillprior.apps.pipeline import ensure_task_files
    from skillprior.sim.teach.generate import check_flag

    assert check_flag(True, "f") is True and check_flag(np.bool_(False), "f") is False
    for bad in ("flase", "false", 0, 1, None):
        with pytest.raises(ValueError, match=r"^f must be true or false, got "):
            check_flag(bad, "f")
    run = run_app(generate_main, "task=tilt", "perception_truth=flase",
                  f"out={tmp_path / 'tilt.h5'}", "progress=false",
                  f"hydra.run.dir={tmp_path / 'run'}", check=False)
    assert str(run.error) == "perception_truth must be true or false, got 'flase'"
    with pytest.raises(ValueError, match="perception_truth must be true or false, got 'yes'"):
        ensure_task_files(tmp_path, 0, ["tilt"], perception_truth="yes", progress=False)
    assert not list(tmp_path.glob("*.h5"))


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True])
def test_jobs_must_be_a_positive_integer(jobs, tmp_path):
    with pytest.raises(ValueError, match="jobs"):
        write_tasks(["tilt", "place"], seed=0, out=tmp_path, jobs=jobs, progress=False)
    assert not list(tmp_path.glob("*.h5"))


@pytest.mark.slow
def test_two_jobs_write_the_files_of_one(rendered_task, tmp_path):
    """Tasks in two processes (one thread each) give the sequential run's file, bit for bit."""
    paths = write_tasks(["tilt", "place"], seed=5, out=tmp_path, jobs=2, n_per_set=1,
                        object_sets=[0], config=PLAIN, progress=False)
    assert [p.name for p in paths] == ["tilt.h5", "place.h5"]
    _assert_same(_contents(rendered_task("tilt", **TILT5)), _contents(tmp_path / "tilt.h5"))
    assert len(read_task(tmp_path / "place.h5").demos) == 1

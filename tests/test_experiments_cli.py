"""The Hydra apps end to end (python -m skillprior.apps.experiment / skillprior.apps.train) on fake
tasks.

One run of each app is a real ``python -m`` process (the resume test's first run, the train
test); the other runs call the same apps in this process (:func:`app_in_process.run_app`:
the same command line, output and run directory, an error raised instead of exit status 1).
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
import torch
from app_in_process import AppRun, run_app
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import skillprior
import skillprior.apps.experiment
from skillprior.experiments.curriculum import run_curriculum
from skillprior.experiments.feature_selection import run_feature_selection
from skillprior.learn.task_skills import load_skills
from skillprior.reports.results import aggregate
from skillprior.runs.folders import clean_json
from skillprior.sim import fake

CONF = Path(__file__).resolve().parents[1] / "conf"
TINY = ["ssvs.num_samples=60", "ssvs.warmup=15", "ssvs.num_chains=1", "progress=false"]


@pytest.fixture(scope="module")
def data_dir(fake_tasks) -> Path:
    return fake_tasks()  # the six tasks, 5 demos per object set (shared: read only)


def _cli(module: str, *args: str) -> subprocess.CompletedProcess:
    """``python -m module args`` in a new interpreter; it must succeed."""
    proc = subprocess.run([sys.executable, "-m", module, *args], capture_output=True,
                          text=True, timeout=300)
    if proc.returncode != 0:
        raise AssertionError(f"{module} failed ({proc.returncode}):\n{proc.stdout}\n"
                             f"{proc.stderr[-4000:]}")
    return proc


def _last_json(proc: subprocess.CompletedProcess) -> dict:
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _experiment(*args: str, check: bool = True) -> AppRun:
    """``python -m skillprior.apps.experiment args``, run in this process."""
    return run_app(skillprior.apps.experiment.main, *args, check=check)


def _fails(run: AppRun, error: type[BaseException], message: str) -> None:
    """The run raised ``error`` with ``message`` in it (the app's exit status 1 and stderr)."""
    assert isinstance(run.error, error) and message in str(run.error), (run.error, run.out)


@pytest.fixture(scope="module")
def all_skills(data_dir):
    return load_skills({t: data_dir / f"{t}.h5" for t in fake.TASK_NAMES})


def ssvs_config(*overrides: str) -> dict:
    """The composed ssvs settings the app runs with (conf/ssvs/ plus TINY's overrides)."""
    with warnings.catch_warnings(), initialize_config_dir(config_dir=str(CONF),
                                                          version_base="1.3"):
        warnings.filterwarnings("ignore", message="(?s).*validated against ConfigStore")
        cfg = compose("experiment", overrides=[*TINY, *overrides])
    return OmegaConf.to_container(cfg.ssvs, resolve=True)


def _same(app, library, where: str = "summary") -> None:
    """The app's summary (JSON) equals the library's for the same seed, key by key."""
    if isinstance(library, dict):
        assert isinstance(app, dict), where
        for k, v in library.items():
            _same(app[k], v, f"{where}.{k}")
    elif isinstance(library, float):
        assert app == pytest.approx(library, rel=1e-12, abs=1e-15), where
    else:
        assert app == library, where


def _lib(summary: dict) -> dict:
    return json.loads(json.dumps(clean_json(summary)))


@pytest.mark.filterwarnings("ignore:(?s).*validated against ConfigStore schema:UserWarning")
def test_configs_compose_for_every_experiment_prior_and_launcher():
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        for exp, priors in (("feature_selection", {"meta", "uniform", "meta_calibrated"}),
                            ("goal_prediction", {"ground_truth", "meta", "uniform", "all",
                                                 "meta_calibrated"}),
                            ("curriculum", {"meta"})):
            cfg = compose("experiment", overrides=[f"experiment={exp}", "ssvs=paper"])
            assert cfg.experiment.name == exp and set(cfg.priors) == priors
            assert cfg.ssvs.kernel == "paper"
            assert cfg.task.tasks == list(fake.TASK_NAMES)
            assert [s for t in cfg.task.tasks for s in cfg.task[t].skills] == \
                [s for t in fake.TASK_NAMES for s in fake.TASK_SKILLS[t]]
        for launcher in ("joblib", "submitit_local", "submitit_slurm"):
            cfg = compose("experiment", overrides=[f"hydra/launcher={launcher}"],
                          return_hydra_config=True)
            assert cfg.hydra.launcher._target_.startswith("hydra_plugins.")
        slurm = cfg.hydra.launcher
        assert "prior" not in compose("experiment")  # every prior of the experiment
        assert compose("experiment", overrides=["prior=uniform"]).prior.kind == "uniform"
        basic = compose("experiment", overrides=["hydra/launcher=basic"],
                        return_hydra_config=True).hydra.launcher
        assert basic._target_.endswith("basic_launcher.BasicLauncher")
        assert slurm.partition and slurm.timeout_min == 60 and slurm.cpus_per_task == 4
        for prior in ("meta", "uniform", "ground_truth", "all"):
            cfg = compose("train", overrides=[f"prior={prior}", "task=cut"])
            assert cfg.prior.kind == prior and cfg.task.tasks == ["cut"]
            assert cfg.task.cut.skills == ["cut_prep", "cut"]
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        for name, n_per_set in (("default", 5), ("quick", 2)):
            for app in ("generate", "pipeline"):
                cfg = compose(app, overrides=[f"sim={name}"])
                assert cfg.sim.n_per_set == n_per_set and cfg.sim.demonstrator.rate_hz == 30.0


@pytest.mark.slow  # 10.4 s: its first run is a new interpreter (6.5 s of imports alone)
def test_experiment_app_prints_json_last_and_resumes(data_dir, all_skills, tmp_path):
    run = tmp_path / "run"
    args = ["experiment=feature_selection", f"data_dir={data_dir}",
            "experiment.repetitions=1", *TINY, f"hydra.run.dir={run}"]
    out = _last_json(_cli("skillprior.apps.experiment", *args))
    for prior in ("meta", "uniform"):
        assert {"precision", "recall", "accuracy", "accuracy_none", "power"} <= set(out[prior])
        assert set(out[prior]["power"]) == {"relevant_minus_prior", "irrelevant_minus_prior"}
    assert {"parts_per_scene", "features_per_component", "relevant_fraction"} <= set(
        out["world"])
    assert out["skipped"] is False and out["experiment"] == "feature_selection"
    # the same numbers as the library call with the same seed and settings
    lib = run_feature_selection(all_skills, repetitions=1, seed=0, ssvs=ssvs_config())
    _same(out, _lib(lib["summary"]))
    for f in (".hydra/config.yaml", ".hydra/config.resolved.yaml", "metrics.json",
              "trials.csv", "summary.json"):
        assert (run / f).is_file(), f
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["status"] == "complete" and metrics["config"]["data_dir"] == str(data_dir)

    # the same command again: skipped, same numbers
    again = _experiment(*args)
    assert "skipping" in again.out
    assert again.last_json()["skipped"] is True
    assert again.last_json()["meta"] == out["meta"]

    # a corrupt metrics.json is recomputed
    (run / "metrics.json").write_text('{"format": "skillprior.metrics/1", "status": "compl')
    redo = _experiment(*args)
    assert "skipping" not in redo.out and redo.last_json()["skipped"] is False
    assert redo.last_json()["meta"] == out["meta"]  # seeded: the same result
    json.loads((run / "metrics.json").read_text())


@pytest.mark.slow  # 10.4 s, in a new interpreter
def test_train_writes_loadable_skills(data_dir, tmp_path):
    run = tmp_path / "train"
    out = _last_json(_cli("skillprior.apps.train", "task=cut", "prior=meta", "seed=3",
                          f"data_dir={data_dir}", *TINY, f"hydra.run.dir={run}"))
    assert set(out["skills"]) == {"cut_prep", "cut"} and "meta" in out
    for skill_name, path in out["skills"].items():
        assert Path(path) == run / skill_name / "skill.pt"
        skill = skillprior.load_skill(path)
        assert skill.components == ["x", "y", "z"] and len(skill.feature_names) == 30
        assert skill.metadata["prior"] == "meta" and skill.metadata["seed"] == 3
        assert skill(torch.zeros(30, dtype=torch.float64)).shape == (3,)
        _, y = skill.rollout(torch.zeros(30, dtype=torch.float64),
                             torch.zeros(3, dtype=torch.float64), torch.tensor(2.0))
        assert y.shape == (skill.num_steps, 3) and torch.isfinite(y).all()
    assert json.loads((run / "metrics.json").read_text())["artefacts"][:2] == \
        ["cut_prep/skill.pt", "cut/skill.pt"]


# under python -m the app's import (skillprior.experiments.runner) hides this warning; pytest
# resets the filters for each test
@pytest.mark.filterwarnings("ignore:(?s).*validated against ConfigStore schema:UserWarning")
@pytest.mark.slow  # 20 s: two submitit job processes
def test_submitit_local_multirun_end_to_end(data_dir, tmp_path):
    sweep = tmp_path / "sweep"
    run = _experiment("-m", "hydra/launcher=submitit_local", "experiment=feature_selection",
                      "experiment.skills=[place,pour]", "experiment.repetitions=1",
                      f"data_dir={data_dir}", *TINY, "seed=0,1", f"hydra.sweep.dir={sweep}")
    assert "Submitit 'local' sweep" in run.out + run.err
    assert list((sweep / ".submitit").glob("*/*_result.pkl"))  # jobs ran as submitit jobs
    seeds = set()
    for job in ("0", "1"):
        metrics = json.loads((sweep / job / "metrics.json").read_text())
        assert metrics["status"] == "complete"
        assert set(metrics["per_skill"]["meta"]) == {"place", "pour"}
        seeds.add(metrics["config"]["seed"])
    assert seeds == {0, 1}
    agg = aggregate(sweep, plots=False)
    assert not agg["partial"]
    (group,) = agg["groups"].values()
    assert group["runs_complete"] == group["runs_expected"] == 2


def test_a_prior_sweep_runs_each_prior_alone_and_aggregates_them_side_by_side(data_dir,
                                                                               tmp_path):
    sweep = tmp_path / "sweep"
    _experiment("-m", "experiment=feature_selection", "prior=meta,uniform",
                "experiment.skills=[place]", "experiment.repetitions=1", f"data_dir={data_dir}",
                *TINY, f"hydra.sweep.dir={sweep}")
    # prior=meta is the calibrated meta prior (conf/prior/meta.yaml): its row is meta_calibrated
    for job, prior in (("0", "meta_calibrated"), ("1", "uniform")):
        metrics = json.loads((sweep / job / "metrics.json").read_text())
        assert set(metrics["summary"]) == {prior, "world"}
        assert {t["prior"] for t in metrics["trials"]} == {prior}
    agg = aggregate(sweep, plots=False)
    (group,) = agg["groups"].values()  # the priors are pooled into one group
    assert group["runs_complete"] == 2 and not agg["partial"]
    assert {r["prior"] for r in agg["rows"]} == {"meta_calibrated", "uniform"}
    # the curriculum grows the meta prior only
    run = _experiment("experiment=curriculum", "prior=uniform", f"data_dir={data_dir}", *TINY,
                      f"hydra.run.dir={tmp_path / 'cur'}", check=False)
    _fails(run, ValueError, "the curriculum grows the meta prior")


def test_a_one_task_run_learns_its_meta_prior_from_the_pool_tasks(data_dir, all_skills,
                                                                  tmp_path):
    """task=push scores push's skills only; the other five tasks (pool_tasks) form the pool,
    and the numbers are the library's for the same targets, as with task=all."""
    args = ["experiment=feature_selection", "task=push", f"data_dir={data_dir}",
            "experiment.repetitions=1", "seed=2", *TINY]
    out = _experiment(*args, f"hydra.run.dir={tmp_path / 'fs'}").last_json()
    metrics = json.loads((tmp_path / "fs" / "metrics.json").read_text())
    assert set(metrics["per_skill"]["meta"]) == {"push_prep", "push"}
    lib = run_feature_selection(all_skills, targets=["push_prep", "push"], repetitions=1,
                                seed=2, ssvs=ssvs_config())
    _same(out, _lib(lib["summary"]))
    assert out["world"]["n_skills"] == 2 and set(out["world"]["per_task"]) == {"push"}
    # without the pool there is nothing to learn the meta prior from
    run = _experiment(*args, "pool_tasks=[]", f"hydra.run.dir={tmp_path / 'nopool'}",
                      check=False)
    _fails(run, ValueError, "no skills of other tasks")
    # a pool task whose file is missing is named
    run = _experiment(*args, f"pool_dir={tmp_path / 'nowhere'}",
                      f"hydra.run.dir={tmp_path / 'missing'}", check=False)
    _fails(run, FileNotFoundError, "nowhere/place.h5 not found")
    # the curriculum of one task: its pool never holds the task's own skills
    cur = ["experiment=curriculum", "task=push", f"data_dir={data_dir}",
           "experiment.repetitions=1", *TINY]
    out = _experiment(*cur, f"hydra.run.dir={tmp_path / 'cur'}").last_json()
    metrics = json.loads((tmp_path / "cur" / "metrics.json").read_text())
    assert {t["skill"] for t in metrics["trials"]} == {"push_prep", "push"}
    assert all(t["pool_skills"] == [] and t["fallback"] for t in metrics["trials"]
               if t["prior"] == "meta")
    lib = run_curriculum({s: all_skills[s] for s in ("push_prep", "push")}, repetitions=1,
                         seed=0, ssvs=ssvs_config())
    _same(out, _lib(lib["summary"]))


def test_a_failed_run_in_a_sweep_is_reported_and_a_relaunch_skips_finished_runs(
        data_dir, tmp_path):
    sweep = tmp_path / "sweep"
    common = ["-m", "experiment.skills=[place]", "experiment.repetitions=1",
              f"data_dir={data_dir}", *TINY, f"hydra.sweep.dir={sweep}"]
    run = _experiment(*common, "experiment.n_demos=5,99", check=False)
    _fails(run, ValueError, "fewer than n_demos=99")  # Hydra re-raises the failed job's error
    assert f"run {sweep / '1'} failed: ValueError: " in run.out  # the job's log line
    assert (sweep / "0" / "metrics.json").is_file()
    failure = json.loads((sweep / "1" / "failure.json").read_text())
    assert failure["status"] == "failed" and "n_demos=99" in failure["error"]
    agg = aggregate(sweep, plots=False)
    assert agg["partial"]
    failed = [p for g in agg["groups"].values() for p in g["problems"]]
    assert [p["status"] for p in failed] == ["failed"]
    assert "experiment.n_demos=99" in failed[0]["overrides"]
    first = (sweep / "0" / "metrics.json").read_text()

    # relaunch (the failing job fixed): the finished job is skipped, the other one runs
    again = _experiment(*common, "experiment.n_demos=5,6")
    assert again.out.count("skipping") == 1 and f"skipping {sweep / '0'}" in again.out
    assert (sweep / "0" / "metrics.json").read_text() == first
    assert not (sweep / "1" / "failure.json").exists()
    assert json.loads((sweep / "1" / "metrics.json").read_text())["config"]["experiment"][
        "n_demos"] == 6
    assert not aggregate(sweep, plots=False)["partial"]

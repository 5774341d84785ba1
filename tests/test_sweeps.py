"""Sweeps that behave: jobs split the cores, and a killed sweep redoes only its unfinished runs.

Real sweeps of the experiment app (subprocesses, fake task files): a submitit_local sweep whose
second job is killed with SIGKILL mid-run and relaunched with the same sweep_id, and a joblib
sweep; each job's metrics.json records the thread pools it ran with.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from skillprior.reports.results import aggregate
from skillprior.runs.threads import (
    ENV_BUDGET,
    available_cores,
    concurrent_jobs,
    job_budget,
    sweep_size,
    thread_budget,
)

TINY = ["experiment=feature_selection", "experiment.skills=[place]", "experiment.repetitions=1",
        "ssvs.num_samples=60", "ssvs.warmup=15", "ssvs.num_chains=1", "progress=false"]
JOBLIB = {"_target_": "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"}
LOCAL = {"_target_": "hydra_plugins.hydra_submitit_launcher.submitit_launcher.LocalLauncher"}
SLURM = {"_target_": "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"}
BASIC = {"_target_": "hydra._internal.core_plugins.basic_launcher.BasicLauncher"}


@pytest.fixture(scope="module")
def data_dir(fake_tasks) -> Path:
    return fake_tasks(n_per_set=5, seed=0)  # shared, read-only


def _env() -> dict:
    env = dict(os.environ)
    for var in (ENV_BUDGET, "SLURM_CPUS_PER_TASK", "OMP_NUM_THREADS", "NUMBA_NUM_THREADS"):
        env.pop(var, None)  # the test process's own settings must not leak into the sweep
    return env


def test_the_thread_rule_on_known_cases():
    assert thread_budget({**JOBLIB, "n_jobs": 4}, 10, cores=16) == 4
    assert thread_budget({**JOBLIB, "n_jobs": -1}, 10, cores=16) == 1
    assert thread_budget({**JOBLIB, "n_jobs": -1}, 2, cores=16) == 8  # only 2 jobs to run
    assert thread_budget({**JOBLIB, "n_jobs": -2}, 30, cores=16) == 1  # 15 at a time
    assert concurrent_jobs({**JOBLIB, "n_jobs": -2}, 30, cores=16) == 15
    assert thread_budget({**JOBLIB, "n_jobs": 32}, 64, cores=16) == 1  # never 0
    assert thread_budget({**LOCAL, "cpus_per_task": None}, 3, cores=16) == 5  # all at once
    assert thread_budget({**LOCAL, "cpus_per_task": 2}, 3, cores=16) == 2
    assert thread_budget({**SLURM, "cpus_per_task": 4}, 100, cores=2) == 4
    assert thread_budget(BASIC, 100, cores=16) == 16  # one job after another
    assert sweep_size(["seed=0,1,2", "prior=meta,uniform", "progress=false"]) == 6
    assert sweep_size(["seed=range(4)"]) == 4 and sweep_size(["seed=1"]) == 1
    assert job_budget({"SLURM_CPUS_PER_TASK": "3", ENV_BUDGET: "8"}) == (3, "slurm")
    assert job_budget({ENV_BUDGET: "8"}) == (8, "sweep") and job_budget({}) == (None, "none")
    with pytest.raises(ValueError, match="n_jobs"):
        thread_budget({**JOBLIB, "n_jobs": 0}, 3, cores=4)
    with pytest.raises(ValueError, match="cpus_per_task"):
        thread_budget({**LOCAL, "cpus_per_task": 0}, 3, cores=4)


def _wait(predicate, timeout: float, what: str, proc=None) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            out = "" if proc is None else _drain(proc)
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}\n{out}")
        time.sleep(0.02)


def _drain(proc) -> str:
    with_timeout = proc.communicate(timeout=300) if proc.poll() is None else proc.communicate()
    return "\n".join(x or "" for x in with_timeout)[-4000:]


def _read(path: Path) -> dict:
    return json.loads(path.read_text())


@pytest.mark.slow
def test_a_killed_job_is_the_only_run_redone_when_the_sweep_is_relaunched(data_dir, tmp_path):
    """submitit_local runs both jobs at once; job 1 is SIGKILLed as soon as it starts computing.
    Relaunching the same command (same sweep_id) skips job 0 and reruns job 1."""
    cmd = [sys.executable, "-m", "skillprior.apps.experiment", "-m",
           "hydra/launcher=submitit_local",
           *TINY, f"data_dir={data_dir}", "seed=0,1", "sweep_id=killed"]
    sweep = tmp_path / "outputs" / "multirun" / "feature_selection" / "killed"
    job = {i: sweep / str(i) for i in range(2)}
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        _wait(lambda: (job[1] / "attempt.json").is_file(), 240, "job 1 to start", proc)
        victim = _read(job[1] / "attempt.json")["pid"]
        assert victim != proc.pid  # the job's own process, not the sweep's
        os.kill(victim, signal.SIGKILL)
        out = _drain(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0, out  # the sweep reports the killed job
    assert not (job[1] / "metrics.json").exists(), "job 1 finished before it was killed"
    # the other job runs in its own process and finishes
    _wait(lambda: (job[0] / "metrics.json").is_file(), 240, "job 0 to finish")
    agg = aggregate(sweep, plots=False)
    assert agg["partial"]
    first = (job[0] / "metrics.json").read_bytes()

    again = subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True,
                           timeout=400)
    log = again.stdout + again.stderr
    assert again.returncode == 0, log[-4000:]
    assert (job[0] / "metrics.json").read_bytes() == first  # not recomputed
    assert _read(job[0] / "attempt.json")["attempt"] == 1
    skipped = sorted(p.parent.name for p in sweep.glob("*/*.log")
                     if "skipping" in p.read_text())
    assert skipped == ["0"], log[-4000:]
    redone = _read(job[1] / "metrics.json")
    assert redone["status"] == "complete" and redone["attempt"] == 2
    assert redone["config"]["seed"] == 1
    assert _read(job[1] / "attempt.json")["pid"] != victim
    assert not aggregate(sweep, plots=False)["partial"]

    # two jobs at once on this machine's cores: each ran cores // 2 threads (at least 1)
    want = max(1, available_cores() // 2)
    for i in range(2):
        threads = _read(job[i] / "metrics.json")["threads"]
        assert threads["budget"] == want and threads["budget_from"] == "sweep"
        assert threads["numba"] == threads["torch"] == want, threads
        assert threads["blas"] in (None, want), threads


@pytest.mark.slow
def test_joblib_jobs_split_the_cores_and_a_basic_sweep_keeps_them(data_dir, tmp_path):
    base = [sys.executable, "-m", "skillprior.apps.experiment", "-m", *TINY, f"data_dir={data_dir}",
            "seed=0,1"]
    for launcher, jobs, want in (("joblib", 2, max(1, available_cores() // 2)),
                                 ("basic", 2, available_cores())):
        sweep = tmp_path / launcher
        extra = ["hydra.launcher.n_jobs=2"] if launcher == "joblib" else []
        proc = subprocess.run([*base, f"hydra/launcher={launcher}", *extra,
                               f"hydra.sweep.dir={sweep}"],
                              env=_env(), capture_output=True, text=True, timeout=400)
        assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
        for i in range(jobs):
            threads = _read(sweep / str(i) / "metrics.json")["threads"]
            assert threads["budget"] == want and threads["budget_from"] == "sweep", threads
            assert threads["numba"] == threads["torch"] == want, (launcher, threads)

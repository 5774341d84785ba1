"""A sweep on a real SLURM: the experiment app through hydra/launcher=submitit_slurm.

The module starts a single-node SLURM with scripts/slurm_local.sh (installing slurm-wlm and munge
with apt-get where they are missing) and stops it afterwards, unless one was already running.
Where the script reports that SLURM cannot run here (exit 3: not root, no apt-get, no package
source) the tests skip with its reason; with SKILLPRIOR_REQUIRE_SLURM=1 (set by .ci/run) they fail
instead. Run alone with ``pytest -m cluster``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from skillprior.reports.results import aggregate

pytestmark = pytest.mark.cluster

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "slurm_local.sh"
CANNOT_RUN = 3


def _script(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=timeout)


def _client_env(lines: str) -> dict:
    """os.environ plus the exports printed by ``slurm_local.sh env``."""
    env = dict(os.environ)
    out = subprocess.run(["bash", "-c", f"{lines}\nenv -0"], capture_output=True, text=True,
                         check=True, env=env).stdout
    new = dict(kv.split("=", 1) for kv in out.split("\0") if "=" in kv)
    for key in ("SLURM_CONF", "PATH", "SLURM_LOCAL_PARTITION"):
        env[key] = new[key]
    return env


@pytest.fixture(scope="module")
def slurm() -> dict:
    """The client environment of a running single-node SLURM (started here if needed)."""
    started = False
    if _script("status", timeout=60).returncode != 0:
        proc = _script("start")
        if proc.returncode == CANNOT_RUN:
            reason = (proc.stderr.strip().splitlines() or ["slurm_local.sh: cannot run"])[-1]
            if os.environ.get("SKILLPRIOR_REQUIRE_SLURM") == "1":
                pytest.fail(f"SKILLPRIOR_REQUIRE_SLURM=1 but {reason}")
            pytest.skip(reason)
        assert proc.returncode == 0, f"slurm_local.sh start failed:\n{proc.stdout}{proc.stderr}"
        started = True
    env = _client_env(_script("env").stdout)
    try:
        yield env
    finally:
        if started:
            stop = _script("stop", timeout=120)
            assert stop.returncode == 0, stop.stdout + stop.stderr
            assert _script("status", timeout=60).returncode == 1  # really stopped


@pytest.fixture(scope="module")
def data_dir(fake_tasks) -> Path:
    return fake_tasks(n_per_set=5, seed=0)  # shared, read-only


def test_the_scheduler_runs_a_batch_job(slurm, tmp_path):
    """sbatch, then the sacct stand-in polled as submitit polls it (``sbatch --wait`` would
    poll every few seconds itself: 10 s for this job against 1.2 s)."""
    out = tmp_path / "out.txt"
    sub = subprocess.run(["sbatch", "--parsable", f"--output={out}",
                          "--wrap", "echo job $SLURM_JOB_ID on $SLURMD_NODENAME"],
                         env=slurm, capture_output=True, text=True, timeout=120)
    assert sub.returncode == 0, sub.stderr
    job_id = sub.stdout.strip().split(";")[0]

    def accounting() -> list[str]:
        return subprocess.run(["sacct", "-o", "JobID,State,NodeList", "--parsable2", "-j",
                               job_id], env=slurm, capture_output=True, text=True, timeout=60,
                              check=True).stdout.splitlines()

    end = time.monotonic() + 120
    while "|COMPLETED|" not in "".join(accounting()[1:]) and time.monotonic() < end:
        time.sleep(0.1)
    # the sacct stand-in reports the finished job as submitit reads it
    acct = accounting()
    assert acct[0] == "JobID|State|NodeList"
    assert acct[1].startswith(f"{job_id}|COMPLETED|"), acct
    assert out.read_text().startswith(f"job {job_id} on ")


def _sweep_cmd(slurm: dict, *overrides: str) -> list[str]:
    """A feature-selection sweep on SLURM; ``overrides`` name its jobs (e.g. ``seed=0,1``)."""
    return [sys.executable, "-m", "skillprior.apps.experiment", "-m",
            "hydra/launcher=submitit_slurm",
            f"hydra.launcher.partition={slurm['SLURM_LOCAL_PARTITION']}",
            "hydra.launcher.cpus_per_task=1", "hydra.launcher.mem_gb=1",
            "hydra.launcher.timeout_min=15",
            "experiment=feature_selection", "experiment.skills=[place,pour]",
            "experiment.repetitions=1", "ssvs.num_samples=60", "ssvs.warmup=15",
            "ssvs.num_chains=1", "progress=false", *overrides]


def test_a_two_job_sweep_runs_on_slurm_end_to_end_and_aggregates(slurm, data_dir, tmp_path):
    sweep = tmp_path / "sweep"
    cmd = _sweep_cmd(slurm, f"data_dir={data_dir}", "seed=0,1", f"hydra.sweep.dir={sweep}")
    proc = subprocess.run(cmd, cwd=tmp_path, env=slurm, capture_output=True, text=True,
                          timeout=900)
    log = (proc.stdout + proc.stderr)[-6000:]
    assert proc.returncode == 0, log
    assert "Submitit 'slurm' sweep" in proc.stdout + proc.stderr
    # one array job of two tasks: submitit's folders are named <array id>_<task>
    folders = sorted(p.name for p in (sweep / ".submitit").iterdir()
                     if re.fullmatch(r"\d+_\d+", p.name))
    assert len(folders) == 2 and {f.split("_")[1] for f in folders} == {"0", "1"}, folders
    array_id = folders[0].split("_")[0]
    seeds = set()
    for job in ("0", "1"):
        metrics = json.loads((sweep / job / "metrics.json").read_text())
        assert metrics["status"] == "complete"
        assert set(metrics["per_skill"]["meta"]) == {"place", "pour"}
        # inside a SLURM job: its allocation (cpus_per_task=1) set the thread pools
        threads = metrics["threads"]
        assert threads["budget_from"] == "slurm" and threads["budget"] == 1, threads
        assert threads["numba"] == threads["torch"] == 1, threads
        seeds.add(metrics["config"]["seed"])
    assert seeds == {0, 1}
    # SLURM's job-completion log lists both tasks of the array as completed (written when a
    # job has left the node, which may be a moment after its result)
    comp = Path(slurm["SLURM_CONF"]).parent / "log" / "jobcomp.txt"

    def completed() -> list[str]:
        text = comp.read_text() if comp.is_file() else ""
        return [line for line in text.splitlines()
                if "JobState=COMPLETED" in line and f" ArrayJobId={array_id} " in f" {line} "]

    end = time.monotonic() + 120
    while len(completed()) < 2 and time.monotonic() < end:
        time.sleep(0.5)
    assert len(completed()) == 2, comp.read_text()[-2000:]
    agg = aggregate(sweep, plots=False)
    assert not agg["partial"]
    (group,) = agg["groups"].values()
    assert group["runs_complete"] == group["runs_expected"] == 2


def _release(fifo: Path) -> None:
    """Open ``fifo`` for writing and close it: a reader blocked on it gets an empty file."""
    try:
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
    except OSError:  # no reader (ENXIO) or no pipe any more
        pass


def test_a_cancelled_slurm_job_fails_the_sweep_and_a_relaunch_redoes_only_it(slurm, data_dir,
                                                                              tmp_path):
    """scancel one job of the array mid-run: the sweep ends with an error (it does not wait
    forever: the sacct stand-in reports the job CANCELLED), and the same command again (same
    sweep_id) skips the finished job and reruns the cancelled one.

    Job 1 reads a copy of the task files whose place.h5 is a named pipe: once started
    (attempt.json written) it blocks on that read until it is cancelled, however soon or late
    scancel lands; before the relaunch the pipe is replaced by the file."""
    held = tmp_path / "held"
    shutil.copytree(data_dir, held)
    pipe = held / "place.h5"
    pipe.unlink()
    os.mkfifo(pipe)
    cmd = _sweep_cmd(slurm, f"data_dir={data_dir},{held}", "seed=0", "sweep_id=cancelled")
    sweep = tmp_path / "outputs" / "multirun" / "feature_selection" / "cancelled"
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=slurm, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        attempt = sweep / "1" / "attempt.json"
        end = time.monotonic() + 300
        while not attempt.is_file() and proc.poll() is None and time.monotonic() < end:
            time.sleep(0.02)
        assert attempt.is_file(), "job 1 did not start"
        victim = json.loads(attempt.read_text())["slurm_job_id"]
        subprocess.run(["scancel", victim], env=slurm, check=True, timeout=60)
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
        _release(pipe)  # a job still blocked (scancel failed) ends instead of waiting 15 min
    assert proc.returncode != 0, out + err
    assert not (sweep / "1" / "metrics.json").exists(), "job 1 finished before it was cancelled"
    end = time.monotonic() + 300
    while not (sweep / "0" / "metrics.json").is_file() and time.monotonic() < end:
        time.sleep(0.2)
    first = (sweep / "0" / "metrics.json").read_bytes()
    pipe.unlink()
    shutil.copy(data_dir / "place.h5", pipe)

    again = subprocess.run(cmd, cwd=tmp_path, env=slurm, capture_output=True, text=True,
                           timeout=900)
    assert again.returncode == 0, (again.stdout + again.stderr)[-4000:]
    assert (sweep / "0" / "metrics.json").read_bytes() == first  # skipped
    assert "skipping" in (sweep / "0" / "experiment.log").read_text()
    redone = json.loads((sweep / "1" / "metrics.json").read_text())
    assert redone["attempt"] == 2 and redone["config"]["data_dir"] == str(held)
    assert json.loads((sweep / "1" / "attempt.json").read_text())["slurm_job_id"] != victim
    assert not aggregate(sweep, plots=False)["partial"]

"""The part extraction's default number of worker processes (perception.task_parts.part_workers):
1 inside a launcher's worker process or where the job has fewer than 2 cores; an explicit
``$SKILLPRIOR_PART_WORKERS`` wins."""

from __future__ import annotations

import os

import pytest
from joblib import Parallel, delayed

from skillprior.perception.task_parts import WORKERS_ENV, part_workers
from skillprior.runs.threads import ENV_BUDGET


@pytest.fixture
def clean_env(monkeypatch):
    for var in (WORKERS_ENV, ENV_BUDGET, "SLURM_CPUS_PER_TASK"):
        monkeypatch.delenv(var, raising=False)
    return monkeypatch


def _in_worker(explicit: str | None) -> tuple[int, int]:
    """part_workers() in this (loky) process, with $SKILLPRIOR_PART_WORKERS = explicit."""
    for var in (WORKERS_ENV, ENV_BUDGET, "SLURM_CPUS_PER_TASK"):
        os.environ.pop(var, None)
    if explicit is not None:
        os.environ[WORKERS_ENV] = explicit
    return os.getpid(), part_workers()


def test_a_joblib_launcher_worker_extracts_in_its_own_process(clean_env):
    # the processes Hydra's joblib launcher runs its jobs in: joblib's loky workers
    rows = Parallel(n_jobs=2, backend="loky")(delayed(_in_worker)(e) for e in (None, None, "2"))
    assert all(pid != os.getpid() for pid, _ in rows)
    assert [n for _, n in rows] == [1, 1, 2]  # the explicit count still wins


def test_fewer_than_two_cores_per_job_gives_one_worker(clean_env):
    clean_env.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})
    assert part_workers() == 2  # the most (MAX_WORKERS)
    clean_env.setattr(os, "sched_getaffinity", lambda pid: {3})
    assert part_workers() == 1  # one CPU in this process's affinity mask
    clean_env.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})
    clean_env.setenv(ENV_BUDGET, "1")  # a sweep's budget: 1 thread per job
    assert part_workers() == 1
    clean_env.setenv("SLURM_CPUS_PER_TASK", "3")  # SLURM's allocation wins over the budget
    assert part_workers() == 2
    clean_env.setenv(WORKERS_ENV, "4")
    assert part_workers() == 4 and part_workers(n_demos=3) == 3

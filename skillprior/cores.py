"""The cores a job may use: its affinity mask, and the thread budget a sweep or SLURM gave it.

Shared by the sweeps' thread budget (:mod:`skillprior.runs.threads`) and the part
extraction's worker pool (:func:`skillprior.perception.task_parts.part_workers`), so both read
the job's limits the same way, and perception need not import the experiments.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any

ENV_BUDGET = "SKILLPRIOR_JOB_THREADS"
"""The environment variable a sweep exports: threads per job."""


def available_cores() -> int:
    """CPUs this process may run on (its affinity mask; ``os.cpu_count()`` where unknown)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def positive_int(x: Any, name: str) -> int:
    """``x`` as an integer ≥ 1; a ValueError naming ``name`` otherwise (0, 1.5, "two")."""
    try:
        n = int(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a positive integer, got {x!r}") from None
    if n < 1 or n != float(x):
        raise ValueError(f"{name}: expected a positive integer, got {x!r}")
    return n


def job_budget(environ: Mapping[str, str] | None = None) -> tuple[int | None, str]:
    """(threads, where from) for the current job: SLURM's allocation, else the sweep's export,
    else (None, ...) — no limit."""
    env = os.environ if environ is None else environ
    if env.get("SLURM_CPUS_PER_TASK"):
        return positive_int(env["SLURM_CPUS_PER_TASK"], "SLURM_CPUS_PER_TASK"), "slurm"
    if env.get(ENV_BUDGET):
        return positive_int(env[ENV_BUDGET], ENV_BUDGET), "sweep"
    return None, "none"


SINGLE_THREADED = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                   "LP_NUM_THREADS": "1"}
"""The environment a spawned worker of a parallel run starts with (BLAS, torch and lavapipe
threads): one thread per process, so that ``n`` processes use ``n`` cores."""


@contextmanager
def environment(values: Mapping[str, str]) -> Iterator[None]:
    """``os.environ`` updated with ``values`` inside the block (the processes started in it
    inherit them), restored after it, a variable that was unset unset again."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v

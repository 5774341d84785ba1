"""Independent jobs (the execution experiment's scenes) in a pool of spawned processes, their
results in the jobs' order.

:func:`ordered_map` calls ``runner(job)`` for every job, in this process (``workers=1``) or in
``workers`` spawned processes (not forked: the parent holds torch's, numba's and SAPIEN's
threads, which a fork does not carry over), each with one thread for torch, numba and BLAS
(:func:`skillprior.runs.threads.limit_threads`), so that ``workers`` processes use ``workers``
cores. ``runner`` travels to each worker once (pickled, with whatever it holds: the plans, the
part library); each job and its result travel on their own. The results come back in the jobs'
order whatever order the workers finish in, so a caller that folds them up gets what a serial
run gives. :func:`scene_workers` is the default number of processes.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from skillprior.cores import SINGLE_THREADED, available_cores, environment, job_budget, positive_int

WORKERS_ENV = "SKILLPRIOR_SCENE_WORKERS"
"""An explicit number of processes for :func:`scene_workers` (wins over the default)."""
WORKER_ENVIRONMENT = {**SINGLE_THREADED, "NUMBA_NUM_THREADS": "1"}
"""The environment each worker starts with (BLAS, numba, lavapipe): one thread per process."""

_RUNNER: Callable[[Any], Any] | None = None


def scene_workers(workers: int | None, n_jobs: int) -> int:
    """The processes for ``n_jobs`` jobs, never more than ``n_jobs`` (at least 1):
    ``workers`` if given, else ``$SKILLPRIOR_SCENE_WORKERS`` if set, else 1 inside a process
    that a pool started (a joblib sweep's job, beside its siblings), else the job's thread
    budget (a sweep's or SLURM's, :func:`skillprior.cores.job_budget`) or the CPUs this process
    may run on. A count below 1 raises ValueError."""
    if workers is None:
        raw = os.environ.get(WORKERS_ENV)
        if raw:
            workers = positive_int(raw, WORKERS_ENV)
        elif multiprocessing.parent_process() is not None:
            workers = 1
        else:
            workers = job_budget()[0] or available_cores()
    workers = positive_int(workers, "workers")
    return max(1, min(workers, int(n_jobs)))


def _start_worker(runner: Callable[[Any], Any]) -> None:
    global _RUNNER
    from skillprior.runs.threads import limit_threads

    limit_threads(1)
    _RUNNER = runner


def _run(job: Any) -> Any:
    assert _RUNNER is not None, "scene_pool: worker started without a runner"
    return _RUNNER(job)


def ordered_map(runner: Callable[[Any], Any], jobs: Iterable[Any], workers: int = 1
                ) -> Iterator[Any]:
    """``runner(job)`` for each job, yielded in the jobs' order (module docstring); a job's
    exception is raised when its turn comes (the pool is shut down, pending jobs cancelled)."""
    jobs = list(jobs)
    workers = positive_int(workers, "workers")
    if workers == 1 or len(jobs) <= 1:
        for job in jobs:
            yield runner(job)
        return
    import concurrent.futures

    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
        initializer=_start_worker, initargs=(runner,))
    try:
        with environment(WORKER_ENVIRONMENT):  # the workers inherit it as they start (on submit)
            futures = [pool.submit(_run, job) for job in jobs]
        for future in futures:
            yield future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)

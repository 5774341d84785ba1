"""Threads per sweep job, so that parallel jobs do not oversubscribe the cores.

Every SSVS batch runs numba's parallel loops on all the threads it may use, and torch and BLAS
have their own pools. A sweep whose jobs run side by side (``hydra/launcher=joblib``,
``submitit_local``) would run jobs × cores threads. The rule, fixed before any timing:

* a job runs ``cores // concurrent jobs`` threads (at least 1), where ``cores`` is the number of
  CPUs this process may run on and ``concurrent jobs`` is
  ``min(jobs in the sweep, n_jobs)`` for joblib (``n_jobs = -1`` → cores, ``-2`` → cores − 1, as
  joblib counts), every job of the sweep for ``submitit_local`` (it starts them all at once), 1
  for Hydra's basic launcher (one job after another);
* a launcher's ``cpus_per_task`` (submitit), when set, is the budget instead;
* inside a SLURM job, ``SLURM_CPUS_PER_TASK`` (what the scheduler allocated) wins over both.

:class:`ThreadBudget` is the Hydra callback that does it (``conf/hydra/sweeps.yaml``, the
experiment and train apps' ``hydra`` defaults): in the sweep's main process it computes the
budget and exports it (``SKILLPRIOR_JOB_THREADS`` and the usual ``OMP/MKL/OPENBLAS/NUMBA``
``_NUM_THREADS``) so that every job process inherits it; at each job's start it applies it with
:func:`limit_threads`. A single run (no ``-m``) is left alone. :func:`thread_counts` reports what
is in effect; run directories record it in ``metrics.json`` (``threads``).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence

from skillprior.cores import ENV_BUDGET, available_cores, job_budget, positive_int

log = logging.getLogger(__name__)

THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
               "NUMBA_NUM_THREADS", "NUMEXPR_NUM_THREADS")


def concurrent_jobs(launcher: Mapping, n_sweep_jobs: int, cores: int) -> int:
    """How many jobs of a sweep of ``n_sweep_jobs`` run at the same time under ``launcher``
    (a ``hydra.launcher`` config: ``_target_`` and its keys)."""
    n_sweep_jobs = positive_int(n_sweep_jobs, "n_sweep_jobs")
    target = str(launcher.get("_target_", ""))
    if target.endswith("JoblibLauncher"):
        n_jobs = launcher.get("n_jobs")
        n_jobs = -1 if n_jobs is None else int(n_jobs)
        if n_jobs == 0:
            raise ValueError("hydra.launcher.n_jobs: 0 is not a number of jobs (joblib)")
        if n_jobs < 0:
            n_jobs = max(1, cores + 1 + n_jobs)
        return min(n_sweep_jobs, n_jobs)
    if target.endswith("LocalLauncher"):  # submitit_local: every job at once
        return n_sweep_jobs
    if target.endswith("SlurmLauncher"):
        return 1  # each job on its own allocation (cpus_per_task)
    return 1  # basic launcher: one job after another


def thread_budget(launcher: Mapping, n_sweep_jobs: int, cores: int | None = None) -> int:
    """Threads per job (module docstring's rule), outside SLURM."""
    cores = available_cores() if cores is None else positive_int(cores, "cores")
    cpus = launcher.get("cpus_per_task")
    if cpus is not None and str(launcher.get("_target_", "")).endswith(
            ("LocalLauncher", "SlurmLauncher")):
        return positive_int(cpus, "hydra.launcher.cpus_per_task")
    return max(1, cores // concurrent_jobs(launcher, n_sweep_jobs, cores))


def sweep_size(task_overrides: Sequence[str]) -> int:
    """Number of jobs Hydra's basic sweeper makes of these command-line overrides."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(list(task_overrides))
    batches = BasicSweeper.split_arguments(parsed, None)
    return max(1, sum(len(b) for b in batches))


def limit_threads(n: int) -> None:
    """Use at most ``n`` threads in numba, torch and BLAS, here and in child processes."""
    n = positive_int(n, "n")
    for var in THREAD_VARS:
        os.environ[var] = str(n)
    import numba
    import torch
    from threadpoolctl import threadpool_limits

    numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    torch.set_num_threads(n)
    threadpool_limits(limits=n)


def thread_counts() -> dict:
    """The thread pools' sizes in effect now: ``{"numba", "torch", "blas", "cores"}``."""
    import numba
    import torch
    from threadpoolctl import threadpool_info

    blas = [p["num_threads"] for p in threadpool_info() if p.get("user_api") == "blas"]
    return {"numba": int(numba.get_num_threads()), "torch": int(torch.get_num_threads()),
            "blas": max(blas) if blas else None, "cores": available_cores()}


try:
    from hydra.experimental.callback import Callback as _Callback
except ImportError:  # pragma: no cover - hydra is a dependency
    _Callback = object


class ThreadBudget(_Callback):
    """Hydra callback: export the per-job thread budget of a sweep, apply it in each job."""

    def on_multirun_start(self, config, **kwargs) -> None:
        hydra = config.hydra
        n = sweep_size(list(hydra.overrides.task))
        budget = thread_budget(hydra.launcher, n)
        os.environ[ENV_BUDGET] = str(budget)
        for var in THREAD_VARS:  # for job processes that start before the callback runs
            os.environ[var] = str(budget)
        log.info("sweep of %d jobs: %d thread(s) per job (%d cores)", n, budget,
                 available_cores())

    def on_job_start(self, config=None, **kwargs) -> None:
        budget, _ = job_budget()
        if budget is not None:
            limit_threads(budget)

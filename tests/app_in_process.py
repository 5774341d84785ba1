"""Run a ``@hydra.main`` app in this process, as ``python -m <app> <args>`` would run it.

:func:`run_app` sets ``sys.argv``, calls the app and captures what it prints; Hydra finds
``conf/`` from the app's file (``HYDRA_MAIN_MODULE=__main__``, as under ``python -m``) and
re-raises an app's exception (``HYDRA_FULL_ERROR=1``) instead of printing it and exiting 1.
Afterwards it undoes what a run leaves behind: Hydra's singletons (GlobalHydra, HydraConfig),
the logging handlers of Hydra's job logging, ``os.environ`` (a sweep's ThreadBudget exports
``SKILLPRIOR_JOB_THREADS`` and ``*_NUM_THREADS``), the thread pools' sizes (its
``limit_threads`` in each job), ``sys.argv`` and the working directory.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import logging
import os
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass


@dataclass
class AppRun:
    """What an in-process run printed, and the exception it raised (None: it succeeded)."""

    out: str
    err: str
    error: BaseException | None

    def last_json(self) -> dict:
        """The last stdout line, parsed (the apps print one JSON object last)."""
        return json.loads(self.out.strip().splitlines()[-1])


def _logging_state() -> dict:
    loggers = [logging.getLogger(), *(lg for lg in logging.Logger.manager.loggerDict.values()
                                      if isinstance(lg, logging.Logger))]
    return {lg: (lg.level, list(lg.handlers), lg.propagate, lg.disabled) for lg in loggers}


def _restore_logging(saved: dict) -> None:
    kept = {h for _, handlers, _, _ in saved.values() for h in handlers}
    for lg in [logging.getLogger(), *logging.Logger.manager.loggerDict.values()]:
        if not isinstance(lg, logging.Logger):
            continue
        for h in lg.handlers:
            if h not in kept:  # Hydra's console and job-log file handlers
                h.close()
        level, handlers, lg.propagate, lg.disabled = saved.get(lg, (logging.NOTSET, [], True,
                                                                    False))
        lg.setLevel(level)
        lg.handlers = list(handlers)


@contextlib.contextmanager
def _restored_process_state() -> Iterator[None]:
    import numba
    import torch
    from hydra.core.singleton import Singleton
    from threadpoolctl import threadpool_limits

    env, argv, cwd = dict(os.environ), list(sys.argv), os.getcwd()
    hydra_state = copy.deepcopy(Singleton.get_state())
    logs = _logging_state()
    n_numba, n_torch = numba.get_num_threads(), torch.get_num_threads()
    blas = threadpool_limits(limits=None)  # records the pools' sizes, changes nothing
    try:
        yield
    finally:
        os.chdir(cwd)
        sys.argv[:] = argv
        for key in set(os.environ) - set(env):
            del os.environ[key]
        os.environ.update(env)
        Singleton.set_state(hydra_state)
        _restore_logging(logs)
        numba.set_num_threads(n_numba)
        torch.set_num_threads(n_torch)
        blas.restore_original_limits()


def run_app(main: Callable[[], object], *args: str, check: bool = True) -> AppRun:
    """Run the Hydra app ``main`` (e.g. ``skillprior.apps.experiment.main``) with command-line
    ``args``; ``check``: an app that raised fails the test, with its output."""
    out, err = io.StringIO(), io.StringIO()
    error = None
    with _restored_process_state():
        os.environ["HYDRA_MAIN_MODULE"] = "__main__"
        os.environ["HYDRA_FULL_ERROR"] = "1"
        sys.argv[:] = [sys.modules[main.__module__].__file__, *args]
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                main()
            except (Exception, SystemExit) as e:  # SystemExit: Hydra's own usage errors
                error = e
    run = AppRun(out.getvalue(), err.getvalue(), error)
    if check and error is not None:
        raise AssertionError(f"{main.__module__} {' '.join(args)} failed: {error!r}\n"
                             f"{run.out}\n{run.err[-4000:]}") from error
    return run

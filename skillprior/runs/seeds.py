"""One experiment over several seeds, each seed its own process and run folder
(``<root>/seed<s>``): the execution experiment's seeds, beside Hydra's ``-m``
sweeps (whose jobs share one process pool and one sweep folder).

:func:`run_seeds` starts ``python -m skillprior.apps.experiment experiment=execution seed=<s>
hydra.run.dir=<root>/seed<s> progress=false <overrides>`` for each seed whose run folder is not
complete (:func:`read_seed`), ``jobs`` at once (each with its share of the cores:
``SKILLPRIOR_JOB_THREADS``); :mod:`skillprior.reports.seeds` tabulates them.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from skillprior.runs.threads import ENV_BUDGET, THREAD_VARS

ROOT = Path(__file__).resolve().parents[2]
"""The checkout: the seeds' processes run there (``data_dir`` and the like are relative to it)."""


def seed_dir(root: Path, seed: int) -> Path:
    return root / f"seed{seed}"


def read_seed(root: Path, seed: int) -> dict[str, Any]:
    """One seed's state: ``{"seed", "status": complete | partial | missing, "summary",
    "wall_s", "tasks_done"}`` from its ``metrics.json`` (complete) or ``partial.json``."""
    d = seed_dir(root, seed)
    metrics = d / "metrics.json"
    if metrics.is_file():
        try:
            m = json.loads(metrics.read_text())
        except ValueError:
            m = {}
        if m.get("status") == "complete" and "summary" in m:
            return {"seed": seed, "status": "complete", "summary": m["summary"],
                    "wall_s": m.get("wall_s"), "tasks_done": m["settings"]["tasks"],
                    "run_dir": str(d)}
    partial = d / "partial.json"
    if partial.is_file():
        try:
            p = json.loads(partial.read_text())
            return {"seed": seed, "status": "partial", "summary": p["summary"],
                    "wall_s": p.get("wall_s"), "tasks_done": p.get("tasks_done", []),
                    "run_dir": str(d)}
        except (ValueError, KeyError):
            pass
    return {"seed": seed, "status": "missing", "summary": None, "wall_s": None,
            "tasks_done": [], "run_dir": str(d)}


def run_seed(root: Path, seed: int, overrides: Sequence[str], threads: int | None) -> int:
    """Run one seed in a fresh process (stdout/stderr to ``<root>/seed<s>.log``); its rc."""
    d = seed_dir(root, seed)
    cmd = [sys.executable, "-m", "skillprior.apps.experiment", "experiment=execution",
           f"seed={seed}", f"hydra.run.dir={d}", "progress=false", *overrides]
    env = dict(os.environ)
    if threads is not None:  # the app's job budget (skillprior.runs.threads)
        env.update({v: str(threads) for v in (ENV_BUDGET, *THREAD_VARS)})
    root.mkdir(parents=True, exist_ok=True)
    with open(root / f"seed{seed}.log", "a") as log:
        log.write(f"$ {' '.join(cmd)}\n")
        log.flush()
        tic = time.perf_counter()
        rc = subprocess.run(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT).returncode
        log.write(f"# rc {rc}, {time.perf_counter() - tic:.1f} s\n")
    return rc


def run_seeds(root: Path, seeds: Sequence[int], jobs: int, overrides: Sequence[str]) -> None:
    """Run every seed not yet complete, ``jobs`` at once; a seed's failure is reported on
    stderr (its log named), not raised."""
    todo = [s for s in seeds if read_seed(root, s)["status"] != "complete"]
    skipped = sorted(set(seeds) - set(todo))
    if skipped:
        print(f"execution_seeds: seeds {skipped} are complete, not rerun")
    threads = max(1, (os.cpu_count() or 1) // jobs) if jobs > 1 else None
    with ThreadPoolExecutor(jobs) as pool:
        rcs = list(pool.map(lambda s: run_seed(root, s, overrides, threads), todo))
    for s, rc in zip(todo, rcs, strict=True):
        if rc:
            print(f"execution_seeds: seed {s} exited with {rc} (see {root}/seed{s}.log)",
                  file=sys.stderr)

"""Time the test suite's tiers as CI runs them: wall seconds and the counts of each outcome.

    .venv/bin/python scripts/bench_tests.py [--out outputs/bench/tests.json] [--tiers fast,all]
                                            [--workers N] [-- PYTEST_ARGS ...]

Each tier is the pytest command ``make test`` / ``make test-all`` run (``-n WORKERS --dist
loadfile``; ``fast``: ``-m "not slow and not cluster"``; ``all``: every test, with
``SKILLPRIOR_REQUIRE_SLURM=1`` as ``.ci/run`` sets it, so a cluster test that cannot start SLURM
fails instead of skipping), in a fresh process from the repository root, one tier after the
other. ``PYTEST_ARGS`` (after ``--``) narrow both tiers, e.g. to a few test files. The JSON
(written atomically) holds per tier the command, its wall seconds, exit status and the counts
pytest's summary line gives (passed, failed, errors, skipped, xfailed, xpassed, deselected),
the total wall seconds, the machine and the load average at the start and the end; the last
line printed is that JSON. Ruff, which the make targets run first, is not timed.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from skillprior.runs.folders import write_json_atomic
from skillprior.runs.machine import load_average, machine_stamp

ROOT = Path(__file__).resolve().parents[1]
TIERS = {"fast": ["-m", "not slow and not cluster"], "all": []}
OUTCOMES = ("passed", "failed", "errors", "skipped", "xfailed", "xpassed", "deselected")
_COUNT = re.compile(r"(\d+) (passed|failed|errors?|skipped|xfailed|xpassed|deselected)\b")


def summary_counts(output: str) -> dict[str, int]:
    """The counts of pytest's final summary line (``== 3 passed, 1 xfailed in 2.0s ==``);
    an outcome it does not name is 0. Raises ValueError when ``output`` has no such line."""
    lines = [ln for ln in output.splitlines()
             if re.search(r"\bin [\d.]+s\b", ln) and _COUNT.search(ln)]
    if not lines:
        raise ValueError("no pytest summary line in the output")
    counts = dict.fromkeys(OUTCOMES, 0)
    for n, what in _COUNT.findall(lines[-1]):
        counts["errors" if what.startswith("error") else what] = int(n)
    return counts


def run_tier(tier: str, workers: int, extra: list[str]) -> dict:
    """Run one tier's pytest command; its command, wall seconds, exit status and counts."""
    command = [sys.executable, "-m", "pytest", "-n", str(workers), "--dist", "loadfile",
               "-p", "no:cacheprovider", *TIERS[tier], *extra]
    env = {**os.environ, **({"SKILLPRIOR_REQUIRE_SLURM": "1"} if tier == "all" else {})}
    start = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    try:
        counts = summary_counts(done.stdout)
    except ValueError as err:
        raise RuntimeError(f"tier {tier!r}: {err} (exit status {done.returncode}):\n"
                           f"{done.stdout[-2000:]}{done.stderr[-2000:]}") from err
    shown = [c if " " not in c else repr(c) for c in command[1:]]
    return {"command": " ".join(["python", *shown]), "wall_s": wall,
            "returncode": done.returncode, **counts}


def main(argv: list[str] | None = None) -> dict:
    argv = sys.argv[1:] if argv is None else list(argv)
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    own = argv[:argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="outputs/bench/tests.json")
    parser.add_argument("--tiers", default="fast,all", help="comma-separated: fast, all")
    parser.add_argument("--workers", type=int, default=None,
                        help="pytest-xdist processes (default: the cores, as the Makefile)")
    args = parser.parse_args(own)
    tiers = [t for t in args.tiers.split(",") if t]
    unknown = [t for t in tiers if t not in TIERS]
    if unknown or not tiers:
        parser.error(f"unknown tier(s) {unknown}; choose from {list(TIERS)}")
    workers = args.workers or len(os.sched_getaffinity(0))
    if workers < 1:
        parser.error("--workers must be at least 1")
    stamp = machine_stamp()
    start = time.perf_counter()
    result = {"source": "scripts/bench_tests.py",
              "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
              **stamp, "workers": workers, "pytest_args": extra, "tiers": {}}
    for tier in tiers:
        result["tiers"][tier] = run_tier(tier, workers, extra)
        t = result["tiers"][tier]
        print(f"{tier}: {t['wall_s']:.0f} s, {t['passed']} passed, {t['failed']} failed, "
              f"{t['xfailed']} xfailed (exit status {t['returncode']})", flush=True)
    result["total_s"] = time.perf_counter() - start
    result["load_average_end"] = load_average()
    write_json_atomic(args.out, result)
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()

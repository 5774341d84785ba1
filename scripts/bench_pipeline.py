"""Benchmark the main job from nothing: every stage's wall time, written as JSON.

    .venv/bin/python scripts/bench_pipeline.py [--out outputs/bench/pipeline.json] [-- overrides]

Runs ``python -m skillprior.pipeline`` as a fresh process with a new, empty data directory and an
empty part cache (both in a temporary folder, removed afterwards unless ``--keep``), then reads
the run's ``metrics.json`` (``timings_s``: demonstrations, parts, each experiment run, total).
Set-up (the venv, Mesa) is excluded: run it after ``make system``. The JSON also holds the load
average at the start and the end (the machines are shared: a loaded machine's figure is not a
quiet one's), the machine's core count, and the overrides passed. The last stdout line is the
JSON. Issue targets (2 cores): total ≤ 240 s.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from skillprior.experiments.runs import write_json_atomic


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="outputs/bench/pipeline.json")
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides for the pipeline")
    args = parser.parse_args(argv)

    work = Path(tempfile.mkdtemp(prefix="skillprior-bench-pipeline-"))
    run_dir = work / "run"
    env = {**os.environ, "SKILLPRIOR_CACHE_DIR": str(work / "cache")}
    cmd = [sys.executable, "-m", "skillprior.pipeline", f"data_dir={work / 'data'}",
           f"hydra.run.dir={run_dir}", *args.overrides]
    load_start = os.getloadavg()
    tic = time.perf_counter()
    proc = subprocess.run(cmd, env=env, check=False)
    wall = time.perf_counter() - tic
    metrics_path = run_dir / "metrics.json"
    if proc.returncode != 0 or not metrics_path.exists():
        raise SystemExit(f"bench_pipeline: the pipeline failed (exit {proc.returncode}); its "
                         f"output is in {work} (kept)")
    timings = json.loads(metrics_path.read_text())["timings_s"]
    result = {
        "timings_s": {k: round(float(v), 2) for k, v in timings.items()},
        "process_wall_s": round(wall, 2),
        "target_total_s": 240.0,
        "load_average_start": [round(x, 2) for x in load_start],
        "load_average_end": [round(x, 2) for x in os.getloadavg()],
        "cpus": os.cpu_count(),
        "machine": platform.platform(),
        "overrides": args.overrides,
        "command": " ".join(cmd[1:]),
    }
    write_json_atomic(Path(args.out), result)
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()

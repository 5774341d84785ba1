"""Benchmark part extraction: the wall time of every task's parts from an empty cache.

    .venv/bin/python scripts/bench_parts.py [--data outputs/data] [--out outputs/bench/parts.json]
                                            [--repeats 1] [--tasks push,cut]

For each task file in ``--data`` (every ``*.h5`` there, or those named by ``--tasks``), the
extraction the evaluation and the experiments run (`skillprior.perception.task_parts.task_parts`:
every demo's `extract_parts` with the file's environment, then `match_parts`) is timed from an
empty part cache (a fresh temporary directory per run), ``--repeats`` times. The JSON holds per
task the median wall seconds over the repeats, every repeat's seconds, the median CPU seconds of
this process (on a shared machine the wall time grows with the load, the CPU time much less),
the median seconds per demo of the first repeat, the number of demos and of part estimates
(one GrabCut result each), and the load average (1, 5, 15 min) before and after, so that a
figure measured on a shared machine says so. The last line printed is that JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
import warnings
from pathlib import Path

from skillprior.perception.task_parts import task_parts
from skillprior.sim.dataset import read_task


def time_task(data, repeats: int) -> dict:
    runs, cpu, per_demo, n_grabcut = [], [], None, 0
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            start, start_cpu = time.perf_counter(), time.process_time()
            parts = task_parts(data, directory=cache)
            runs.append(time.perf_counter() - start)
            cpu.append(time.process_time() - start_cpu)
        if per_demo is None:
            per_demo = statistics.median(parts.seconds)
            n_grabcut = sum(len(ps.estimates) for demo in parts.matched for ps in demo.values())
    return {"seconds": statistics.median(runs), "runs": runs,
            "cpu_seconds": statistics.median(cpu), "n_demos": len(data.demos),
            "median_seconds_per_demo": per_demo, "estimates": n_grabcut}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", default="outputs/data")
    parser.add_argument("--out", default="outputs/bench/parts.json")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--tasks", default=None, help="comma-separated task names")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    files = sorted(Path(args.data).glob("*.h5"))
    if args.tasks:
        wanted = set(args.tasks.split(","))
        files = [f for f in files if f.stem in wanted]
        missing = wanted - {f.stem for f in files}
        if missing:
            parser.error(f"no task file for {sorted(missing)} in {args.data}")
    if not files:
        parser.error(f"no .h5 task files in {args.data}")

    result = {"load_average_start": os.getloadavg(), "cpus": os.cpu_count(),
              "python": platform.python_version(), "repeats": args.repeats,
              "threads": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS")},
              "tasks": {}}
    for f in files:
        data = read_task(f)
        result["tasks"][data.task] = time_task(data, args.repeats)
        print(f"{data.task}: {result['tasks'][data.task]['seconds']:.1f} s", flush=True)
    result["total_seconds"] = sum(t["seconds"] for t in result["tasks"].values())
    result["total_cpu_seconds"] = sum(t["cpu_seconds"] for t in result["tasks"].values())
    result["target_total_seconds"] = 60.0
    result["load_average_end"] = os.getloadavg()

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result, indent=2))
    os.replace(tmp, out)
    print(json.dumps(result))


if __name__ == "__main__":
    main()

"""Benchmark part extraction: the wall time of every task's parts from an empty cache.

    .venv/bin/python scripts/bench_parts.py [--data outputs/data] [--out outputs/bench/parts.json]
                                            [--repeats 1] [--tasks push,cut] [--refit warm,kmeans]
                                            [--inputs single_view_tracked] [--workers 1]

For each task file in ``--data`` (every ``*.h5`` there, or those named by ``--tasks``) and each
GrabCut re-fit named by ``--refit`` (``PartConfig.refit``; default: the default config's), the
extraction the evaluation and the experiments run (`skillprior.perception.task_parts.task_parts`:
every demo's `extract_parts` with the file's environment, then `match_parts`) is timed from an
empty part cache (a fresh temporary directory per run), ``--repeats`` times, on the models and
poses named by ``--inputs`` (default the pipeline's, `skillprior.data.views.DEFAULT_INPUTS`;
files without head-Kinect records fall back to the fused models and true poses) and with
``--workers`` processes over the demos (default: the extraction's own default,
`skillprior.perception.task_parts.part_workers`; the JSON records the number used). The JSON
holds per task the median wall seconds over the repeats, every repeat's seconds, the median CPU
seconds of this process (on a shared machine the wall time grows with the load, the CPU time
much less; with more than one worker the extraction's CPU time is the workers', not counted),
the median seconds per demo of the first repeat, the number of demos and of part estimates
(one GrabCut result each), the mean part IoU of the first repeat's parts (the evaluation's
metric, `skillprior.perception.evaluate.evaluate_task` on the same parts, untimed), and the load
average (1, 5, 15 min) before and after, so that a figure measured on a shared machine says so.
With one re-fit the tasks sit under ``tasks``; with several under ``refits[<name>]["tasks"]``.
The last line printed is that JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
import warnings
from pathlib import Path

from skillprior.data import read_task
from skillprior.data.views import DEFAULT_INPUTS, INPUTS, resolve_inputs, with_inputs
from skillprior.perception.evaluate import evaluate_task
from skillprior.perception.part_sets import PartConfig
from skillprior.perception.task_parts import CACHE_ENV, task_parts
from skillprior.runs.folders import write_json_atomic
from skillprior.runs.machine import load_average, machine_stamp


def time_task(data, repeats: int, config: PartConfig, inputs: str,
              workers: int | None) -> dict:
    runs, cpu, per_demo, n_grabcut, iou = [], [], None, 0, None
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            previous = os.environ.get(CACHE_ENV)
            os.environ[CACHE_ENV] = cache  # the evaluation below reads these parts back
            try:
                start, start_cpu = time.perf_counter(), time.process_time()
                kw = {} if workers is None else {"workers": workers}
                parts = task_parts(data, config=config, **kw)
                runs.append(time.perf_counter() - start)
                cpu.append(time.process_time() - start_cpu)
                if per_demo is None:
                    per_demo = statistics.median(parts.seconds)
                    n_grabcut = sum(len(ps.estimates) for demo in parts.matched
                                    for ps in demo.values())
                    metrics, _, _ = evaluate_task(data, config=config, inputs=inputs)
                    if not metrics["from_cache"]:
                        raise RuntimeError("the evaluation re-extracted the parts")
                    iou = metrics["mean_part_iou"]
            finally:
                if previous is None:
                    os.environ.pop(CACHE_ENV, None)
                else:
                    os.environ[CACHE_ENV] = previous
    return {"seconds": statistics.median(runs), "runs": runs,
            "cpu_seconds": statistics.median(cpu), "n_demos": len(data.demos),
            "median_seconds_per_demo": per_demo, "estimates": n_grabcut,
            "mean_part_iou": iou}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", default="outputs/data")
    parser.add_argument("--out", default="outputs/bench/parts.json")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--tasks", default=None, help="comma-separated task names")
    parser.add_argument("--inputs", default=DEFAULT_INPUTS, choices=sorted(INPUTS),
                        help="the models and poses the parts come from")
    parser.add_argument("--workers", type=int, default=None,
                        help="processes over the demos (default: the extraction's default)")
    parser.add_argument("--refit", default=PartConfig().refit,
                        help="comma-separated PartConfig.refit values (warm, kmeans)")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    if args.workers is not None and args.workers < 1:
        parser.error("--workers must be at least 1")
    files = sorted(Path(args.data).glob("*.h5"))
    if args.tasks:
        wanted = set(args.tasks.split(","))
        files = [f for f in files if f.stem in wanted]
        missing = wanted - {f.stem for f in files}
        if missing:
            parser.error(f"no task file for {sorted(missing)} in {args.data}")
    if not files:
        parser.error(f"no .h5 task files in {args.data}")
    refits = args.refit.split(",")
    try:
        configs = {r: PartConfig(refit=r) for r in refits}
    except ValueError as err:
        parser.error(str(err))

    try:  # the extraction's own default where it has one (older code: one process)
        from skillprior.perception.task_parts import part_workers
        workers = part_workers(args.workers)
    except ImportError:
        workers = 1
    result = {**machine_stamp(), "repeats": args.repeats,
              "threads": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS")},
              "target_total_seconds": 60.0, "inputs": args.inputs, "workers": workers}
    tables = {r: {"tasks": {}} for r in refits}
    for f in files:
        data = read_task(f)
        data = with_inputs(data, resolve_inputs(data, args.inputs))
        for r, config in configs.items():
            t = tables[r]["tasks"][data.task] = time_task(data, args.repeats, config, args.inputs,
                                                          args.workers)
            print(f"{data.task} ({r}): {t['seconds']:.1f} s, {t['cpu_seconds']:.1f} s CPU, "
                  f"IoU {t['mean_part_iou']}", flush=True)
    for table in tables.values():
        table["total_seconds"] = sum(t["seconds"] for t in table["tasks"].values())
        table["total_cpu_seconds"] = sum(t["cpu_seconds"] for t in table["tasks"].values())
    if len(refits) == 1:
        result.update(tables[refits[0]], refit=refits[0])
    else:
        result["refits"] = tables
    result["load_average_end"] = load_average()

    write_json_atomic(args.out, result)
    print(json.dumps(result))


if __name__ == "__main__":
    main()

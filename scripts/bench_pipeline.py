"""Benchmark the main job: every stage's wall time, written as JSON.

    .venv/bin/python scripts/bench_pipeline.py [--out outputs/bench/pipeline.json] [-- overrides]
    .venv/bin/python scripts/bench_pipeline.py --experiments-only --data-dir outputs/data \\
        [--cache-dir DIR] [--baseline-src DIR] [--repeats 1] [-- overrides]

From nothing (the default): runs ``python -m skillprior.apps.pipeline`` as a fresh process with a
new, empty data directory and an empty part cache (both in a temporary folder, removed
afterwards unless ``--keep``), then reads the run's ``metrics.json`` (``timings_s``:
demonstrations, parts, each experiment run, total). Set-up (the venv, Mesa) is excluded: run it
after ``make system``. Issue target (2 cores): total ≤ 240 s.

``--experiments-only``: the main job on an existing data directory (``--data-dir``, its six task
files made with the job's seed and sim settings, so none is generated) and part cache
(``--cache-dir``, else ``$SKILLPRIOR_CACHE_DIR`` or the default), so the demonstrations are
only read and the parts come from the cache; the figure is the experiment runs' wall time
(``experiments_s``, the sum of their ``timings_s``; issue target ≤ 60 s on 2 cores for the four
feature-selection and goal-prediction runs: pass ``-- experiments=[feature_selection,
goal_prediction]`` to leave out the execution run, which the main job has since run after them).
``--baseline-src DIR``: also run the pipeline of another source tree (a copy with
``skillprior/`` and ``conf/``, e.g. the code before a change: run from ``DIR`` with
``PYTHONPATH=DIR``, same venv) alternately with this one, ``--repeats`` times each, so that both
see the same load; the JSON then has both, their ratio of medians, and ``identical_results``:
whether the two runs' job summaries and every experiment run's summary, per-skill table and
trials are equal, number for number.

The JSON also holds the load average at the start and the end (the machines are shared: a
loaded machine's figure is not a quiet one's), the machine's core count, the overrides and the
commands. The last stdout line is the JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from skillprior.runs.folders import write_json_atomic
from skillprior.runs.machine import load_average, machine_stamp

TASKS = ("place", "push", "tilt", "cut", "pour", "wipe")
RUN_KEYS = ("summary", "per_skill", "trials")
"""What ``identical_results`` compares in every experiment run's metrics.json."""


def pipeline_module(src: Path | None) -> str:
    """The main job's module in ``src``'s tree (None: this one): ``skillprior.apps.pipeline``, or
    ``skillprior.pipeline`` in a tree from before the apps had their own package."""
    if src is not None and (Path(src) / "skillprior" / "pipeline.py").is_file():
        return "skillprior.pipeline"
    return "skillprior.apps.pipeline"


def run_pipeline(run_dir: Path, data_dir: Path, overrides: list[str], cache_dir: Path | None,
                 src: Path | None = None) -> dict:
    """One pipeline process (from ``src``'s tree if given); returns its metrics.json with
    ``process_wall_s`` and ``command`` added. SystemExit if it fails."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["SKILLPRIOR_CACHE_DIR"] = str(cache_dir)
    if src is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(src), *filter(None, [env.get("PYTHONPATH")])])
    cmd = [sys.executable, "-m", pipeline_module(src), f"data_dir={data_dir}",
           f"hydra.run.dir={run_dir}", *overrides]
    tic = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=src, check=False)
    wall = time.perf_counter() - tic
    metrics_path = run_dir / "metrics.json"
    if proc.returncode != 0 or not metrics_path.exists():
        raise SystemExit(f"bench_pipeline: the pipeline failed (exit {proc.returncode}); its "
                         f"output is in {run_dir} (kept)")
    metrics = json.loads(metrics_path.read_text())
    metrics["process_wall_s"] = wall
    metrics["command"] = " ".join(cmd[1:]) + (f" (from {src})" if src is not None else "")
    return metrics


def experiment_seconds(timings: dict) -> float:
    """The experiment runs' wall time: every ``timings_s`` key but the other stages and the
    total."""
    return sum(float(v) for k, v in timings.items()
               if k not in ("demonstrations_s", "parts_s", "total_s"))


def run_outputs(metrics: dict) -> dict:
    """The job's results and each experiment run's :data:`RUN_KEYS` (for the comparison)."""
    run_dir = Path(metrics["run_dir"])
    runs = {}
    for key in metrics["results"]:
        exp, parts = key.split("/")
        run = json.loads((run_dir / f"{exp}-{parts}" / "metrics.json").read_text())
        runs[key] = {k: run.get(k) for k in RUN_KEYS}
    return {"results": metrics["results"], "runs": runs}


def _rounded(timings: dict) -> dict:
    return {k: round(float(v), 2) for k, v in timings.items()}


def experiments_only(args, work: Path) -> dict:
    data_dir = Path(args.data_dir)
    missing = [t for t in TASKS if not (data_dir / f"{t}.h5").is_file()]
    if missing:
        raise SystemExit(f"bench_pipeline --experiments-only: {data_dir} lacks the task files "
                         f"of {missing} (it reuses a data dir; run the pipeline once first)")
    cache = Path(args.cache_dir) if args.cache_dir else None
    sources = {"current": None}
    if args.baseline_src:
        base = Path(args.baseline_src).resolve()
        module = base / (pipeline_module(base).replace(".", "/") + ".py")
        if not module.is_file() or not (base / "conf").is_dir():
            raise SystemExit(f"--baseline-src {base}: no skillprior/apps/pipeline.py (or "
                             "skillprior/pipeline.py) and conf/ there")
        sources = {"baseline": base, "current": None}
    runs: dict[str, list[dict]] = {k: [] for k in sources}
    for i in range(args.repeats):
        for label, src in sources.items():
            runs[label].append(run_pipeline(work / f"run-{label}-{i}", data_dir.resolve(),
                                            args.overrides, cache, src))
    result = {}
    for label, ms in runs.items():
        exp = [experiment_seconds(m["timings_s"]) for m in ms]
        result[label] = {"experiments_s": round(statistics.median(exp), 2),
                         "experiments_s_each": [round(x, 2) for x in exp],
                         "timings_s": [_rounded(m["timings_s"]) for m in ms],
                         "process_wall_s": [round(m["process_wall_s"], 2) for m in ms],
                         "command": ms[0]["command"]}
    if "baseline" in runs:
        result["ratio_experiments"] = round(result["current"]["experiments_s"]
                                            / result["baseline"]["experiments_s"], 3)
        per_run = {k: [float(m["timings_s"][k]) for m in runs["current"]]
                   for k in runs["current"][0]["timings_s"]}
        base_run = {k: [float(m["timings_s"][k]) for m in runs["baseline"]]
                    for k in runs["baseline"][0]["timings_s"] if k in per_run}
        result["ratio_per_stage"] = {k: round(statistics.median(per_run[k])
                                              / statistics.median(v), 3)
                                     for k, v in base_run.items() if statistics.median(v) > 0}
        outs = [run_outputs(m) for label in runs for m in runs[label]]
        result["identical_results"] = all(o == outs[0] for o in outs[1:])
    result["target_experiments_s"] = 60.0
    result["data_dir"] = str(data_dir)
    result["cache_dir"] = None if cache is None else str(cache)
    result["repeats"] = args.repeats
    return result


def from_nothing(args, work: Path) -> dict:
    metrics = run_pipeline(work / "run", work / "data", args.overrides, work / "cache")
    return {"timings_s": _rounded(metrics["timings_s"]),
            "process_wall_s": round(metrics["process_wall_s"], 2), "target_total_s": 240.0,
            "command": metrics["command"]}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=None,
                        help="default outputs/bench/pipeline.json (--experiments-only: "
                             "outputs/bench/pipeline_experiments.json)")
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder")
    parser.add_argument("--experiments-only", action="store_true",
                        help="reuse --data-dir and the part cache; time the experiment runs")
    parser.add_argument("--data-dir", default="outputs/data")
    parser.add_argument("--cache-dir", default=None)
    parser.add_argument("--baseline-src", default=None)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("overrides", nargs="*", help="Hydra overrides for the pipeline")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    if not args.experiments_only and (args.baseline_src or args.cache_dir):
        parser.error("--baseline-src and --cache-dir go with --experiments-only")
    out = Path(args.out or ("outputs/bench/pipeline_experiments.json" if args.experiments_only
                            else "outputs/bench/pipeline.json"))

    work = Path(tempfile.mkdtemp(prefix="skillprior-bench-pipeline-"))
    stamp = machine_stamp()
    result = experiments_only(args, work) if args.experiments_only else from_nothing(args, work)
    result.update({
        **stamp, "load_average_end": load_average(),
        "overrides": args.overrides,
    })
    write_json_atomic(out, result)
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()

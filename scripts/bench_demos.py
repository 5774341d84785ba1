"""Benchmark the demonstrations stage from nothing: wall seconds per task, and same-output check.

    .venv/bin/python scripts/bench_demos.py [--tasks all] [--n-per-set 5] [--seed 0]
        [--src DIR] [--data DIR] [--compare DIR] [--out outputs/bench/demos.json]

Runs the main job's demonstrations stage (``skillprior.apps.pipeline.ensure_task_files``, one task
after another, as ``make run`` does) in a fresh Python process, into an empty data directory
(``--data``, default a temporary one), and times each task (wall seconds, generation and the
HDF5 write, the shader compilation of the process's first picture included); ``--jobs N``: the
tasks at once in N processes instead (``write_tasks(jobs=N)``; one total). ``--src``: run the
code of another source tree (e.g. an export of an earlier commit, ``git archive``) by putting it
first on ``PYTHONPATH``: a before/after pair measured in one session. ``--compare DIR``: compare
every dataset of each written file with ``DIR/<task>.h5`` array by array (h5py; values, dtype
and shape; attributes as JSON text) and report the names that differ. The JSON holds the
per-task and total seconds, the load average at start and end, the core count and the command;
the last stdout line is the JSON. Issue target (2 cores): the six tasks in <= 60 s.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from skillprior.runs.folders import write_json_atomic
from skillprior.runs.machine import load_average, machine_stamp

_CHILD = """
import json, sys, time
from skillprior.apps.pipeline import ensure_task_files
data, seed, n_per_set, jobs = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
tasks = sys.argv[5:]
out = {}
if jobs > 1:  # all tasks at once, `jobs` processes (skillprior.sim.teach.generate.write_tasks)
    from skillprior.sim.teach.generate import write_tasks
    t = time.perf_counter()
    write_tasks(tasks, seed, out=data, jobs=jobs, n_per_set=n_per_set, progress=False)
    out["all"] = time.perf_counter() - t
    tasks = []
for task in tasks:
    t = time.perf_counter()
    ensure_task_files(data, seed, tasks=[task], sim={"n_per_set": n_per_set}, progress=False)
    out[task] = time.perf_counter() - t
print(json.dumps(out))
"""


def compare_files(a: Path, b: Path) -> list[str]:
    """Names of the datasets and attributes that differ between two HDF5 files (or exist in
    only one), array by array (values with NaN equal to NaN, dtype, shape)."""
    import h5py
    import numpy as np

    def items(f):
        out = {}

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                out[f"D:{name}"] = obj[()]
            for k, v in obj.attrs.items():
                out[f"A:{name}@{k}"] = v
        visit("/", f)
        f.visititems(visit)
        return out

    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        ia, ib = items(fa), items(fb)
    differ = sorted(set(ia) ^ set(ib))
    for key in sorted(set(ia) & set(ib)):
        x, y = np.asarray(ia[key]), np.asarray(ib[key])
        same = x.dtype == y.dtype and x.shape == y.shape and (
            np.array_equal(x, y, equal_nan=x.dtype.kind == "f"))
        if not same:
            differ.append(key)
    return differ


def main(argv: list[str] | None = None) -> dict:
    from skillprior.sim.tasks import TASK_NAMES

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--n-per-set", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--src", default=None, help="source tree to run (default this one)")
    parser.add_argument("--data", default=None, help="data directory (default a temporary one)")
    parser.add_argument("--compare", default=None, help="directory of files to compare with")
    parser.add_argument("--jobs", type=int, default=1,
                        help="> 1: the tasks in that many processes (write_tasks(jobs=...))")
    parser.add_argument("--out", default="outputs/bench/demos.json")
    args = parser.parse_args(argv)
    tasks = list(TASK_NAMES) if args.tasks == "all" else args.tasks.split(",")
    unknown = [t for t in tasks if t not in TASK_NAMES]
    if unknown:
        raise SystemExit(f"bench_demos: unknown tasks {unknown}; known: {TASK_NAMES} or all")
    data = Path(args.data or tempfile.mkdtemp(prefix="skillprior-bench-demos-")).resolve()
    data.mkdir(parents=True, exist_ok=True)
    if any(data.glob("*.h5")):
        raise SystemExit(f"bench_demos: {data} already holds task files (it must start empty)")
    env = dict(os.environ)
    if args.src:
        env["PYTHONPATH"] = os.pathsep.join([str(Path(args.src).resolve()),
                                             env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    cmd = [sys.executable, "-c", _CHILD, str(data), str(args.seed), str(args.n_per_set),
           str(args.jobs), *tasks]
    stamp = machine_stamp()
    tic = time.perf_counter()
    # run outside this tree (its directory would come first on sys.path, before --src)
    proc = subprocess.run(cmd, env=env, cwd=data, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - tic
    if proc.returncode != 0:
        raise SystemExit(f"bench_demos: generation failed (exit {proc.returncode}):\n"
                         f"{proc.stderr[-3000:]}")
    per_task = json.loads(proc.stdout.strip().splitlines()[-1])
    result = {
        "tasks_s": {t: round(v, 2) for t, v in per_task.items()},
        "demonstrations_s": round(sum(per_task.values()), 2),
        "process_wall_s": round(wall, 2),
        "target_s": 60.0,
        "n_per_set": args.n_per_set,
        "jobs": args.jobs,
        "seed": args.seed,
        "src": str(Path(args.src).resolve()) if args.src else str(Path.cwd()),
        "data": str(data),
        **stamp, "load_average_end": load_average(),
        "command": " ".join([Path(sys.argv[0]).name, *(argv if argv is not None
                                                        else sys.argv[1:])]),
    }
    if args.compare:
        result["differ"] = {t: compare_files(data / f"{t}.h5", Path(args.compare) / f"{t}.h5")
                            for t in tasks}
    write_json_atomic(Path(args.out), result)
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()

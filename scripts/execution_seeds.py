"""The execution experiment over several seeds, and its table (issue 10: "three seeds").

    .venv/bin/python scripts/execution_seeds.py                         # seeds 0 1 2
    .venv/bin/python scripts/execution_seeds.py --seeds 0 1 2 --jobs 2  # two at a time
    .venv/bin/python scripts/execution_seeds.py --root outputs/execution_seeds/quick \\
        -- 'task.tasks=[place,push]' experiment.executions=1            # Hydra overrides
    .venv/bin/python scripts/execution_seeds.py --collect               # the table only

Each seed runs as its own process, ``python -m skillprior.apps.experiment experiment=execution
seed=<s> hydra.run.dir=<root>/seed<s> progress=false <overrides>``; a seed whose run directory
holds a complete ``metrics.json`` (status ``complete``) is not started again (the app itself
would also skip it when the config is the same). ``--jobs 2`` runs two seeds at once (each
seed's process gets its share of the cores: ``SKILLPRIOR_JOB_THREADS``).

Then ``<root>/seeds.json`` (atomically): per seed its status (``complete``; ``partial`` — a
run that stopped, with the tasks it finished, from its ``partial.json``; ``missing``), wall
time and per prior / control the success overall and per skill; and over the complete seeds
the mean ± sd (sample sd, n − 1) per prior / control and skill. ``<root>/seeds.md``: the same
as a markdown table (``scripts/readme_results.py --execution <root>`` puts it in the README).
A table with partial or missing seeds says so in its first line.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from skillprior.runs.folders import write_json_atomic, write_text_atomic  # noqa: E402
from skillprior.runs.threads import ENV_BUDGET, THREAD_VARS  # noqa: E402

DEFAULT_ROOT = Path("outputs/execution_seeds/default")
PAPER = 0.778  # the paper's execution success (Sec. V-D) beside the meta prior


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


def _entries(summary: Mapping) -> list[str]:
    return [*summary.get("priors", []), *summary.get("controls", [])]


def aggregate(seeds: Sequence[Mapping], status: str = "complete") -> dict[str, Any]:
    """Per prior / control and skill, mean ± sd (n − 1) of the success rate over the seeds of
    ``status`` (complete; ``partial``: the tasks each finished); plus the median wall time
    per execution per task over them."""
    done = [s for s in seeds if s["status"] == status]
    out: dict[str, Any] = {"n_seeds": len(done), "seeds": [s["seed"] for s in done],
                           "status": status}
    if not done:
        return out
    names = _entries(done[0]["summary"])
    for name in names:
        rates: dict[str, list[float]] = {}
        for s in done:
            for k, v in s["summary"][name]["success"].items():
                if v is not None:
                    rates.setdefault(k, []).append(float(v))
        out[name] = {k: {"mean": float(np.mean(v)),
                         "sd": float(np.std(v, ddof=1)) if len(v) > 1 else None, "n": len(v)}
                     for k, v in rates.items()}
        reasons: dict[str, dict[str, int]] = {}
        for s in done:
            for skill, counts in s["summary"][name].get("reasons", {}).items():
                for label, c in counts.items():
                    reasons.setdefault(skill, {}).setdefault(label, 0)
                    reasons[skill][label] += int(c)
        out[name]["reasons"] = reasons
        per_task: dict[str, list[float]] = {}
        for s in done:
            wall = s["summary"][name].get("wall_s_per_execution") or {}
            for t, v in (wall.get("tasks") or {}).items():
                if v is not None:
                    per_task.setdefault(t, []).append(float(v))
        out[name]["wall_s_per_execution_median_of_seeds"] = {
            t: float(np.median(v)) for t, v in per_task.items()}
    return out


def _pct(m: Mapping | None) -> str:
    if not m:
        return "—"
    sd = "" if m.get("sd") is None else f" ± {100 * m['sd']:.1f}"
    return f"{100 * m['mean']:.1f}{sd}"


def markdown(seeds: Sequence[Mapping], agg: Mapping, root: Path) -> str:
    """The table: one row per prior / control, columns overall and per skill (mean ± sd %),
    then the failures' reasons and the wall time per execution."""
    done = [s for s in seeds if s["status"] == agg.get("status", "complete")]
    lines = []
    incomplete = [s for s in seeds if s["status"] != "complete"]
    seeds_txt = ", ".join(str(s["seed"]) for s in done) or "none"
    what = "" if agg.get("status", "complete") == "complete" else "PARTIAL runs of "
    head = (f"Execution success (%) over {what}seeds {seeds_txt} (mean ± sd over {len(done)} "
            f"seeds), from `{root}`")
    if incomplete:
        head += "; INCOMPLETE: " + ", ".join(
            f"seed {s['seed']} {s['status']}"
            + (f" (tasks done: {', '.join(s['tasks_done']) or 'none'})"
               if s["status"] == "partial" else "") for s in incomplete)
    lines += [head + ".", ""]
    if not done:
        return "\n".join(lines)
    first = done[0]["summary"]
    names = _entries(first)
    skills = list(dict.fromkeys(k for s in done for k in s["summary"][names[0]]["success"]
                                if k != "overall"))
    lines += ["| | overall | " + " | ".join(skills) + " |",
              "|---|---|" + "---|" * len(skills)]
    for n in names:
        label = f"{n} (paper {100 * PAPER:.1f})" if n == "meta" else n
        lines.append(f"| {label} | {_pct(agg[n].get('overall'))} | "
                     + " | ".join(_pct(agg[n].get(s)) for s in skills) + " |")
    lines += ["", f"Failures per skill, summed over the {len(done)} seeds (reason: count):", ""]
    lines += ["| | " + " | ".join(skills) + " |", "|---|" + "---|" * len(skills)]
    for n in names:
        cells = []
        for s in skills:
            r = agg[n]["reasons"].get(s) or {}
            cells.append("; ".join(f"{k} {v}" for k, v in sorted(r.items(),
                                                                  key=lambda kv: -kv[1]))
                         or "—")
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    tasks = list(dict.fromkeys(t for s in done for t in (
        s["summary"][names[0]].get("wall_s_per_execution") or {}).get("tasks", {})))
    if tasks:
        lines += ["", "Wall time per execution of a task's skills (s; median over its "
                  "executions, median over the seeds):", "",
                  "| | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
        for n in names:
            w = agg[n]["wall_s_per_execution_median_of_seeds"]
            lines.append(f"| {n} | " + " | ".join(
                f"{w[t]:.1f}" if t in w else "—" for t in tasks) + " |")
    walls = [s["wall_s"] for s in done if s.get("wall_s") is not None]  # partial: so far
    if walls:
        label = "whole run" if not what else "until it stopped"
        lines += ["", f"Wall time per seed ({label}, s): " + ", ".join(
            f"seed {s['seed']} {s['wall_s']:.0f}" for s in done if s.get("wall_s") is not None)
            + f"; {os.cpu_count()} CPUs."]
    return "\n".join(lines)


def collect(root: Path, seeds: Sequence[int]) -> dict[str, Any]:
    """Read the seeds' runs, write seeds.json and seeds.md under ``root``; the JSON."""
    states = [read_seed(root, s) for s in seeds]
    agg = aggregate(states)
    if not agg["n_seeds"]:  # nothing complete: the partial runs' figures, marked as such
        agg = aggregate(states, "partial")
    result = {"root": str(root), "seeds": states, "aggregate": agg,
              "complete": all(s["status"] == "complete" for s in states)}
    write_json_atomic(root / "seeds.json", result)
    write_text_atomic(root / "seeds.md", markdown(states, agg, root) + "\n")
    return result


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    overrides: list[str] = []
    if "--" in argv:
        k = argv.index("--")
        argv, overrides = argv[:k], argv[k + 1:]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--root", type=Path, default=DEFAULT_ROOT)
    parser.add_argument("--jobs", type=int, default=1, help="seeds run at once (default 1)")
    parser.add_argument("--collect", action="store_true", help="only write the table")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    if len(set(args.seeds)) != len(args.seeds) or any(s < 0 for s in args.seeds):
        parser.error(f"--seeds: distinct non-negative ints, got {args.seeds}")
    root = args.root
    if not args.collect:
        todo = [s for s in args.seeds if read_seed(root, s)["status"] != "complete"]
        skipped = sorted(set(args.seeds) - set(todo))
        if skipped:
            print(f"execution_seeds: seeds {skipped} are complete, not rerun")
        threads = max(1, (os.cpu_count() or 1) // args.jobs) if args.jobs > 1 else None
        with ThreadPoolExecutor(args.jobs) as pool:
            rcs = list(pool.map(lambda s: run_seed(root, s, overrides, threads), todo))
        for s, rc in zip(todo, rcs, strict=True):
            if rc:
                print(f"execution_seeds: seed {s} exited with {rc} (see {root}/seed{s}.log)",
                      file=sys.stderr)
    result = collect(root, args.seeds)
    print(json.dumps({"complete": result["complete"], "seeds.json": str(root / "seeds.json"),
                      "seeds.md": str(root / "seeds.md"),
                      "status": {s["seed"]: s["status"] for s in result["seeds"]}}))
    return 0 if result["complete"] else 1


if __name__ == "__main__":
    sys.exit(main())

"""The table of one experiment over several seeds (:mod:`skillprior.runs.seeds`): the execution
experiment's success per prior / control and skill, mean ± sd over the seeds.

:func:`collect` writes ``<root>/seeds.json`` (atomically): per seed its status (``complete``;
``partial`` — a run that stopped, with the tasks it finished, from its ``partial.json``;
``missing``), wall time and per prior / control the success overall and per skill; and over the
complete seeds the mean ± sd (sample sd, n − 1) per prior / control and skill. ``<root>/seeds.md``:
the same as a markdown table (``scripts/readme_results.py --execution <root>`` puts it in the
README). A table with partial or missing seeds says so in its first line.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from skillprior.reports.paper import PAPER
from skillprior.runs.folders import write_json_atomic, write_text_atomic
from skillprior.runs.seeds import read_seed

PAPER_SUCCESS = PAPER["execution_success"]
"""The paper's execution success (Sec. V-D), shown beside the meta prior."""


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
        label = f"{n} (paper {100 * PAPER_SUCCESS:.1f})" if n == "meta" else n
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

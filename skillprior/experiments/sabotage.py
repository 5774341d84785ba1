"""The sabotaged control's direction sweep: which 5 cm goal errors each skill's check catches.

The headline ``sabotaged`` control displaces the ground-truth skills' goal 5 cm along the task
frame's x only. The sweep (``experiment.sabotage_directions=true`` of the execution experiment)
executes the same rules with the goal displaced 5 cm along each of the task frame's six axis
directions (:func:`skillprior.skill.plan.sabotage_directions`, fixed before any run) in the same
scenes, and reports per direction and skill how often the check failed them and why:

* :func:`sweep_controls` — the control name each direction is executed under
  (``sabotaged<direction>``, e.g. ``sabotaged-y``; the direction the headline ``sabotaged``
  control already executes is taken from its trials, not run twice).
* :func:`sweep_summary` — ``{<direction>: {"offset_m", "executed_as", "n", "failed", "fails",
  "per_skill": {<skill>: {"n", "failed", "fails", "reasons"}}}}`` from the run's trials.
* :func:`sweep_table` — the same as a markdown table (``sabotage_directions.md`` in the run
  directory, :data:`TABLE_FILE`).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

from skillprior.skill.plan import sabotage_directions

PREFIX = "sabotaged"
"""A direction's control name is ``PREFIX + direction`` (``sabotaged+y``)."""
TABLE_FILE = "sabotage_directions.md"
"""The sweep's markdown table in the run directory."""


def sweep_controls(controls: Sequence[str], sabotage_offset: Sequence[float],
                   distance: float | None = None
                   ) -> tuple[dict[str, tuple[float, float, float]], dict[str, str]]:
    """(control name → goal displacement (3,) m for the directions to execute, direction →
    the control name whose trials are that direction's).

    A direction equal to ``sabotage_offset`` is executed as ``"sabotaged"`` when that control
    is among ``controls`` (the same plans in the same scenes: its trials are the direction's).
    """
    offsets = sabotage_directions() if distance is None else sabotage_directions(distance)
    headline = tuple(float(v) for v in sabotage_offset)
    execute: dict[str, tuple[float, float, float]] = {}
    executed_as: dict[str, str] = {}
    for d, off in offsets.items():
        if "sabotaged" in controls and off == headline:
            executed_as[d] = "sabotaged"
        else:
            executed_as[d] = PREFIX + d
            execute[PREFIX + d] = off
    return execute, executed_as


def _label(row: Mapping) -> str:
    return row.get("failure") or row["reason"]


def _counts(rows: Sequence[Mapping]) -> dict[str, Any]:
    failed = [r for r in rows if not r["success"]]
    return {"n": len(rows), "failed": len(failed),
            "fails": len(failed) / len(rows) if rows else None,
            "reasons": dict(sorted(Counter(_label(r) for r in failed).items()))}


def sweep_summary(trials: Sequence[Mapping], skills: Sequence[str],
                  executed_as: Mapping[str, str],
                  offsets: Mapping[str, Sequence[float]] | None = None) -> dict[str, Any]:
    """Per direction (``executed_as``'s order): ``offset_m`` (3,), ``executed_as`` (the
    control whose rows are the direction's), ``n`` executions, ``failed`` count, ``fails``
    (rate, None without rows), ``reasons`` (label: count over all skills) and ``per_skill``:
    the same per skill of ``skills``. ``trials``: the run's rows (``prior``, ``skill``,
    ``success``, ``reason``, ``failure``); ``offsets``: direction → displacement (default
    :func:`sabotage_directions`)."""
    offsets = dict(offsets or sabotage_directions())
    unknown = [d for d in executed_as if d not in offsets]
    if unknown:
        raise ValueError(f"directions {unknown} have no offset; known: {list(offsets)}")
    out = {}
    for d, name in executed_as.items():
        rows = [r for r in trials if r["prior"] == name]
        total = _counts(rows)
        out[d] = {"offset_m": [float(v) for v in offsets[d]], "executed_as": name,
                  "n": total["n"], "failed": total["failed"], "fails": total["fails"],
                  "reasons": total["reasons"],
                  "per_skill": {s: _counts([r for r in rows if r["skill"] == s])
                                for s in skills}}
    return out


def _cell(c: Mapping) -> str:
    return "—" if not c["n"] else f"{c['failed']}/{c['n']}"


def _reasons(c: Mapping) -> str:
    return "; ".join(f"{k} {v}" for k, v in c["reasons"].items()) or "—"


def sweep_table(summary: Mapping[str, Mapping], skills: Sequence[str],
                ground_truth: Sequence[Mapping] | None = None) -> str:
    """Markdown: per skill (rows) and direction (columns) the failed / executed count, an
    ``overall`` row with the rate, then the reasons; with ``ground_truth`` (the
    ``ground_truth`` control's rows) a column of its failures beside them, so a direction's
    failures can be told from the check's or executor's own."""
    dirs = list(summary)
    distance = max((abs(v) for s in summary.values() for v in s["offset_m"]), default=0.0)
    gt = ground_truth is not None
    head = ["skill", *(["ground_truth"] if gt else []), *dirs]
    rule = "|".join(["---"] * len(head))
    lines = [f"Sabotaged control, direction sweep: the ground-truth skills with the goal "
             f"displaced {100 * distance:g} cm along each axis direction of the task frame "
             "(base_link's axes), in the same scenes. Failed / executed per skill (a check "
             "that catches a direction fails every execution)"
             + ("; ground_truth: the undisplaced rules' failures." if gt else "."), "",
             "| " + " | ".join(head) + " |", f"|{rule}|"]
    rows = list(ground_truth or [])

    def gt_cell(skill: str | None) -> list[str]:
        if not gt:
            return []
        sel = [r for r in rows if skill is None or r["skill"] == skill]
        return [_cell(_counts(sel))]

    for s in skills:
        lines.append("| " + " | ".join([s, *gt_cell(s),
                                        *(_cell(summary[d]["per_skill"][s]) for d in dirs)])
                     + " |")
    overall = [f"{_cell(summary[d])} ({100 * summary[d]['fails']:.1f} %)"
               if summary[d]["n"] else "—" for d in dirs]
    lines.append("| " + " | ".join(["**overall**", *gt_cell(None), *overall]) + " |")
    lines += ["", "Reasons of the failures (label: count):", "",
              "| " + " | ".join(["skill", *dirs]) + " |",
              "|" + "|".join(["---"] * (len(dirs) + 1)) + "|"]
    for s in skills:
        lines.append("| " + " | ".join([s, *(_reasons(summary[d]["per_skill"][s])
                                             for d in dirs)]) + " |")
    return "\n".join(lines) + "\n"

"""The main job's results table: each experiment's overall means for each kind of parts beside
the paper's (:func:`results_table`, markdown for ``results.md`` and the README), the world's
structure under the feature-selection table (:func:`world_lines`), the execution experiment's
success per skill with its numbers of executions under its table (:func:`execution_lines`),
and the console's short form (:func:`console_table`: without the per-skill tables)."""

from __future__ import annotations

from skillprior.reports.paper import PAPER
from skillprior.reports.results import comparison_table

TITLES = {"feature_selection": "Feature selection (Figs. 8–10)",
          "goal_prediction": "Goal prediction (Fig. 11)",
          "execution": "Execution (Sec. V-D: 77.8 % on the real PR2)"}
DETAIL = "##### "
"""The heading of a table that ``results.md`` has and the console leaves out."""


def execution_lines(aggregates: dict) -> str:
    """Markdown: per kind of parts, the execution experiment's success per skill and overall
    for each prior and control, as "rate (successes/executions)"; empty without rows.

    ``aggregates``: parts → (aggregate of its run directory, the directory)."""
    out = []
    for parts, (agg, _) in aggregates.items():
        rows = [r for r in agg.get("rows", []) if r["metric"] == "success" and r["n"]]
        if not rows:
            continue
        names = list(dict.fromkeys(r["prior"] for r in rows))
        units = [u for u in dict.fromkeys(str(r["value"]) for r in rows) if u != "overall"]
        got = {(r["prior"], str(r["value"])): r for r in rows}
        out.append(f"{DETAIL}Execution per skill ({parts} parts): success (successes / "
                   "executions)\n")
        out.append("| skill | " + " | ".join(names) + " |")
        out.append("|---" * (len(names) + 1) + "|")
        for u in [*units, "overall"]:
            cells = []
            for n in names:
                r = got.get((n, u))
                cells.append("—" if r is None else f"{100 * r['mean']:.1f} % "
                             f"({round(r['mean'] * r['n'])}/{r['n']})")
            out.append(f"| {'**overall**' if u == 'overall' else u} | " + " | ".join(cells)
                       + " |")
        out.append("")
    if not out:
        return ""
    return "\n".join(out) + ("\nmeta is the paper's meta prior, meta_calibrated the calibrated "
                             "one (docs/decisions.md); ground_truth (the task's rules) and "
                             "sabotaged (the rules with the goal displaced 5 cm) are controls "
                             "in the same scenes: they should succeed and fail. The paper's "
                             "77.8 % is its meta prior's on the real PR2, with extracted "
                             "parts.\n")


def world_lines(summaries: dict) -> str:
    """Markdown: the world's structure per kind of parts (the feature-selection summaries'
    ``world``) beside the paper's; empty if no summary has one.

    ``summaries``: parts → a feature-selection summary."""
    paper = PAPER["world"]
    lines = []
    for parts, summary in summaries.items():
        w = (summary or {}).get("world")
        if not w:
            continue
        lo, hi = paper["features_per_component_range"]
        lines.append(f"- {parts} parts: {w['parts_per_scene']:.1f} parts per scene (paper "
                     f"{paper['parts_per_scene']:.1f}), M = {w['features_per_component']:.1f} "
                     f"features per skill component (paper {paper['features_per_component']:.0f}"
                     f", {lo}–{hi}), {100 * w['relevant_fraction']:.1f} % of the (feature, "
                     f"component) pairs relevant (paper {100 * paper['relevant_fraction']:.2f} %)")
    return "World structure (the scored skills' data):\n\n" + "\n".join(lines) + "\n" \
        if lines else ""


def results_table(aggregates: dict, summaries: dict | None = None) -> str:
    """Markdown: per experiment, our overall means for each kind of parts beside the paper's
    (each accuracy beside the accuracy of selecting nothing); under the feature-selection table
    the world's structure (:func:`world_lines`) where ``summaries`` has it.

    ``aggregates``: (experiment, parts) → (aggregate of its run directory, the directory);
    ``summaries``: (experiment, parts) → the run's summary (optional)."""
    sections = []
    for experiment in dict.fromkeys(e for e, _ in aggregates):
        by_parts = {p: found for (e, p), found in aggregates.items() if e == experiment}
        section = (f"#### {TITLES.get(experiment, experiment)}\n\n"
                   + comparison_table(experiment, by_parts))
        world = world_lines({p: s for (e, p), s in (summaries or {}).items()
                             if e == experiment})
        detail = execution_lines(by_parts) if experiment == "execution" else ""
        sections.append(section + ("\n" + world if world else "")
                        + ("\n" + detail if detail else ""))
    return "\n".join(sections)


def console_table(table: str) -> str:
    """The markdown ``table`` as the console shows it: the headings and the table rows (the
    notes under each table and the per-skill tables, :data:`DETAIL`, are in ``results.md``)."""
    keep, detail = [], False
    for ln in table.splitlines():
        if ln.startswith(("#### ", DETAIL)):
            detail = ln.startswith(DETAIL)
        if not detail and ln.startswith(("#### ", "|")):
            keep.append(ln)
    out = []
    for ln in keep:
        if ln.startswith("#### ") and out:
            out.append("")
        out.append(ln)
    return "\n".join(out)

"""The main job's results table: each experiment's overall means for each kind of parts beside
the paper's (:func:`results_table`, markdown for ``results.md`` and the README), the world's
structure under the feature-selection table (:func:`world_lines`), and the console's short form
(:func:`console_table`)."""

from __future__ import annotations

from skillprior.reports.paper import PAPER
from skillprior.reports.results import comparison_table

TITLES = {"feature_selection": "Feature selection (Figs. 8–10)",
          "goal_prediction": "Goal prediction (Fig. 11)"}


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
        sections.append(section + ("\n" + world if world else ""))
    return "\n".join(sections)


def console_table(table: str) -> str:
    """The markdown ``table`` as the console shows it: the headings and the table rows (the
    notes under each table are in ``results.md``)."""
    keep = [ln for ln in table.splitlines() if ln.startswith(("#### ", "|"))]
    out = []
    for ln in keep:
        if ln.startswith("#### ") and out:
            out.append("")
        out.append(ln)
    return "\n".join(out)

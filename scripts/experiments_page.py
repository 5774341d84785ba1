"""The experiments page's figures (``docs/experiments.md``) from committed run artefacts.

    .venv/bin/python scripts/experiments_page.py              # rewrite the page's blocks
    .venv/bin/python scripts/experiments_page.py --check      # exit 1 if a block would change
    .venv/bin/python scripts/experiments_page.py --archive-seeds outputs/execution_seeds/three
    .venv/bin/python scripts/experiments_page.py --archive-diagnose \
        outputs/diagnose_meta/oracle outputs/diagnose_meta/extracted
    .venv/bin/python scripts/experiments_page.py --archive-directions outputs/sabotage_directions
    .venv/bin/python scripts/experiments_page.py --archive-guards outputs/goal_guards/*
    .venv/bin/python scripts/experiments_page.py --archive-curriculum outputs/curriculum
    .venv/bin/python scripts/experiments_page.py --archive-refinement outputs/refinement/<date>/<t>

The archives (committed, small):

* ``docs/runs/execution_seeds/``: ``python -m skillprior.apps.execution_seeds``'s
  ``seeds.json`` and ``seeds.md`` as it wrote them, each seed's ``summary.json`` and
  ``trials.csv`` (``seed<s>/``), and ``run.json`` (date, machine, CPUs, the command).
* ``docs/runs/diagnose_meta/``: ``experiment=diagnose_meta``'s ``summary.json`` and the
  analyses of its ``metrics.json`` the page quotes, per parts (``oracle/``, ``extracted/``),
  the oracle run's ``diagnose_meta.png``, and ``run.json``.
* ``docs/runs/goal_guards/``: goal_prediction runs with one guard on
  (``experiment.clip_features=0`` or ``experiment.unobserved_features=impute``), each
  aggregated by ``python -m skillprior.apps.results <run>``: ``<parts>-<guard>/results.json``
  (the aggregate's goal RMSE rows) and ``run.json``; the unguarded figures are the main job's.
* ``docs/runs/shuffled_labels/``: ``scripts/shuffled_labels.py``'s JSON and ``run.json``
  (it writes them there itself).
* ``docs/runs/curriculum/``: ``experiment=curriculum``'s ``summary.json``, its curve
  (``curve.json``) and ``run.json``.
* ``docs/runs/refinement/``: ``experiment=refinement``'s ``summary.json``, each skill's
  before / after successes and acceptance (``per_skill.json``) and ``run.json``.
* ``docs/runs/sabotage_directions/``: ``experiment.sabotage_directions=true``'s
  ``sabotage_directions.md``, its summary's ``sabotage_directions`` (``sweep.json``) and
  ``run.json``.

Each block of :data:`DOC_BLOCKS` is rendered from its archive alone (deterministic, no run):
``scripts/docs_blocks.py`` rewrites them with the docs' other blocks; this script's own
command rewrites only this page's. The execution table itself (block ``execution-results``) is
``scripts/readme_results.py``'s, read from the same ``docs/runs/execution_seeds``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import statistics
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

PAGE = Path("docs/experiments.md")
MAIN_JOB = Path("docs/runs/main_job")
SEEDS = Path("docs/runs/execution_seeds")
DIAGNOSE = Path("docs/runs/diagnose_meta")
DIRECTIONS = Path("docs/runs/sabotage_directions")
GUARDS = Path("docs/runs/goal_guards")
CURRICULUM = Path("docs/runs/curriculum")
SHUFFLED = Path("docs/runs/shuffled_labels")
REFINEMENT = Path("docs/runs/refinement")
GUARD_KEYS = ("experiment.clip_features", "experiment.unobserved_features")
"""goal_prediction's two guards (options, off by default)."""
MAIN_JOB_FILES = "the main job's task files (outputs/data, seed 0, perceived truth-free)"
"""What the archived runs read (their ``data_dir``), as ``run.json`` records it."""
PARTS = ("oracle", "extracted")
PRIORS = ("meta", "uniform", "meta_calibrated")
PAPER_PRECISION_RECALL = {"meta": (48.9, 64.9), "uniform": (18.4, 5.7)}
"""The paper's precision and recall (%), Figs. 8 and 9 (as README's table)."""
DIAGNOSE_KEYS = ("settings", "scores", "data_step", "groups", "false_positive_causes",
                 "ranking", "twins", "ridge_check", "pool_relevant_fraction",
                 "base_rate_offset", "theta")
"""The analyses of diagnose_meta's metrics.json the archive keeps (those present)."""


# ---------------------------------------------------------------------------------- archives
def _write_json(path: Path, obj) -> None:
    from skillprior.runs.folders import write_json_atomic

    write_json_atomic(path, obj)


def _copy(src: Path, dst: Path) -> None:
    from skillprior.runs.folders import copy_file_atomic

    copy_file_atomic(src, dst)


def _experiment_command(run: Path) -> str:
    """The ``skillprior.apps.experiment`` command line of the Hydra run ``run`` (its
    overrides less Hydra's own and the machine's ``data_dir``)."""
    import yaml

    overrides = yaml.safe_load((run / ".hydra" / "overrides.yaml").read_text()) or []
    return "python -m skillprior.apps.experiment " + " ".join(
        o for o in overrides if not o.startswith(("hydra.", "data_dir=")))


def _span(starts: Sequence[str], ends: Sequence[str]) -> str:
    """``"<date> <start> – <end>"`` (UTC) from ISO time stamps (``metrics.json``'s)."""
    first, last = min(starts), max(ends)
    day, start = first[:10], first[11:19]
    end = last[11:19] if last[:10] == day else f"{last[:10]} {last[11:19]}"
    return f"{day} {start} – {end} UTC"


def _run_json(dst: Path, date: str, command: str, **extra) -> None:
    from skillprior.runs.machine import machine_stamp

    stamp = machine_stamp()
    _write_json(dst / "run.json", {"date": date, "machine": stamp["machine"],
                                   "cpus": stamp["cpus"], "command": command, **extra})


def archive_seeds(src: Path, dst: Path = SEEDS, command: str | None = None) -> Path:
    """Copy an ``execution_seeds`` root's small artefacts into ``dst`` (see the module
    docstring); ``seeds.json`` and ``seeds.md`` unchanged. Refuses an incomplete root."""
    table = src / "seeds.json"
    if not table.is_file():
        raise FileNotFoundError(f"{table} is missing: not an execution_seeds root")
    seeds = json.loads(table.read_text())
    if not seeds.get("complete"):
        raise ValueError(f"{src}: not every seed is complete; finish it first")
    for name in ("seeds.json", "seeds.md"):
        _copy(src / name, dst / name)
    started, finished = [], []
    for s in seeds["seeds"]:
        run = src / f"seed{s['seed']}"
        for name in ("summary.json", "trials.csv"):
            _copy(run / name, dst / f"seed{s['seed']}" / name)
        metrics = json.loads((run / "metrics.json").read_text())
        started.append(metrics["started"])
        finished.append(metrics["finished"])
    command = command or f"python -m skillprior.apps.execution_seeds --root {seeds['root']}"
    _run_json(dst, _span(started, finished), command, data_dir=MAIN_JOB_FILES,
              seeds=[s["seed"] for s in seeds["seeds"]])
    return dst


def archive_diagnose(runs: Sequence[Path], dst: Path = DIAGNOSE) -> Path:
    """Copy diagnose_meta runs (one per parts, named by their ``parts`` setting) into
    ``dst/<parts>/``: ``summary.json`` and ``analyses.json`` (the metrics the page quotes),
    and the first run's plot."""
    import yaml

    dates, commands = [], []
    for i, run in enumerate(runs):
        metrics_path = run / "metrics.json"
        if not metrics_path.is_file():
            raise FileNotFoundError(f"{metrics_path} is missing: not a finished run")
        metrics = json.loads(metrics_path.read_text())
        if metrics.get("status") != "complete":
            raise ValueError(f"{run}: the run is not complete")
        config = yaml.safe_load((run / ".hydra" / "config.yaml").read_text())
        parts = config["parts"]
        out = dst / parts
        _copy(run / "summary.json", out / "summary.json")
        _write_json(out / "analyses.json", {k: metrics[k] for k in DIAGNOSE_KEYS
                                            if k in metrics})
        if i == 0 and (run / "diagnose_meta.png").is_file():
            _copy(run / "diagnose_meta.png", dst / "diagnose_meta.png")
        commands.append(_experiment_command(run))
        dates.append((metrics["started"], metrics["finished"]))
    _run_json(dst, _span([d[0] for d in dates], [d[1] for d in dates]), "; ".join(commands),
              data_dir=MAIN_JOB_FILES)
    return dst


def archive_directions(run: Path, dst: Path = DIRECTIONS) -> Path:
    """Copy an execution run with ``experiment.sabotage_directions=true`` into ``dst``."""
    metrics = json.loads((run / "metrics.json").read_text())
    if metrics.get("status") != "complete":
        raise ValueError(f"{run}: the run is not complete")
    sweep = metrics["summary"].get("sabotage_directions")
    if not sweep:
        raise ValueError(f"{run}: no sabotage_directions in its summary (run it with "
                         "experiment.sabotage_directions=true)")
    _copy(run / "sabotage_directions.md", dst / "sabotage_directions.md")
    _write_json(dst / "sweep.json", {"sabotage_directions": sweep,
                                     "wall_s": metrics.get("wall_s"),
                                     "executions": metrics["settings"]["execution"]
                                     ["executions"]})
    _run_json(dst, _span([metrics["started"]], [metrics["finished"]]), _experiment_command(run),
              data_dir=MAIN_JOB_FILES)
    return dst


# --------------------------------------------------------------------------------- renderers
def _load(path: Path):
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing")
    return json.loads(path.read_text())


def _pct(x: float, digits: int = 1) -> str:
    return f"{100 * x:.{digits}f}"


def _run_line(archive: Path) -> str:
    info = _load(archive / "run.json")
    return f"run {info['date']}, {info['cpus']} CPUs"


def render_main_job(archive: Path) -> str:
    """The main job's priors side by side (``archive/metrics.json``: feature selection and
    goal prediction, oracle and extracted parts), with the ratios to the uniform prior."""
    from skillprior.reports.paper import PAPER

    results = _load(archive / "metrics.json")["results"]
    lines = [f"From `{archive}` (seed 0, 9 skills × 10 repetitions, N = 5; "
             f"{_run_line(archive)}). Mean over the trials; "
             "× uniform: the ratio to the uniform prior's figure on the same trials.", "",
             "| parts | prior | precision (%) | recall (%) | precision × uniform | "
             "recall × uniform | accuracy (%) | selecting nothing (%) | posterior − prior, "
             "relevant / irrelevant | goal RMSE (cm) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for parts in PARTS:
        fs, gp = results[f"feature_selection/{parts}"], results[f"goal_prediction/{parts}"]
        uni = fs["uniform"]
        for prior in PRIORS:
            r = fs[prior]
            power = r.get("power") or {}
            shift = (f"{power['relevant_minus_prior']:+.3f} / "
                     f"{power['irrelevant_minus_prior']:+.3f}" if power else "—")
            lines.append(
                f"| {parts} | {prior} | {_pct(r['precision'])} | {_pct(r['recall'])} | "
                f"{r['precision'] / uni['precision']:.2f} | {r['recall'] / uni['recall']:.2f} | "
                f"{_pct(r['accuracy'])} | {_pct(r['accuracy_none'])} | {shift} | "
                f"{gp[prior]['rmse_cm']:.2f} |")
    paper, pu = PAPER["feature_selection"]["meta"], PAPER["feature_selection"]["uniform"]
    lines.append(
        f"| paper | meta | {_pct(paper['precision'])} | {_pct(paper['recall'])} | "
        f"{paper['precision'] / pu['precision']:.2f} | {paper['recall'] / pu['recall']:.2f} | "
        f"{_pct(paper['accuracy'])} | {_pct(1 - PAPER['relevant_fraction'])} | — | "
        f"{PAPER['goal_prediction']['meta']['rmse_cm']:.2f} |")
    lines += ["", "World (the scored skills' data): " + "; ".join(
        _world(parts, results[f"feature_selection/{parts}"]["world"]) for parts in PARTS)
        + _world_differs(results) + "."]
    lines += ["", "Goal RMSE (cm, ± 1 s.e.), in increasing order:", ""]
    order = ("ground_truth", "meta", "meta_calibrated", "uniform", "all")
    for parts in PARTS:
        gp = results[f"goal_prediction/{parts}"]
        ranked = sorted((p for p in order if p in gp), key=lambda p: gp[p]["rmse_cm"])
        lines.append(f"- {parts}: " + " < ".join(
            f"{p} {gp[p]['rmse_cm']:.2f} ± {gp[p]['rmse_cm_sem']:.2f}" for p in ranked))
    paper_goal = PAPER["goal_prediction"]
    lines.append("- paper: " + " < ".join(
        f"{p} {paper_goal[p]['rmse_cm']:.2f}" for p in sorted(
            paper_goal, key=lambda p: paper_goal[p]["rmse_cm"])))
    return "\n".join(lines)


def _world(parts: str, w: Mapping) -> str:
    return (f"{parts} parts {w['parts_per_scene']:.1f} parts per scene, "
            f"M = {w['features_per_component']:.1f} features per component, "
            f"{_pct(w['relevant_fraction'])} % of the pairs relevant")


def _world_differs(results: Mapping) -> str:
    """The tasks whose parts per scene differ between the parts (``; cut: 5.0 oracle, 6.0
    extracted``), or ``""``."""
    per = {p: results[f"feature_selection/{p}"]["world"].get("per_task", {}) for p in PARTS}
    out = []
    for task in per[PARTS[0]]:
        values = [per[p].get(task, {}).get("parts_per_scene") for p in PARTS]
        if None not in values and len(set(values)) > 1:
            out.append(f"{task}: " + ", ".join(f"{v:.1f} {p}" for v, p in
                                               zip(values, PARTS, strict=True)))
    return ("; parts per scene differ only in " + "; ".join(out)) if out else ""


def _per_skill(archive: Path, experiment: str, metric: str) -> dict[tuple[str, str], float]:
    rows = _load(archive / experiment / "results.json")["rows"]
    return {(r["prior"], str(r["value"])): r["mean"] for r in rows if r["metric"] == metric}


def render_goal_skills(archive: Path) -> str:
    """The ground truth's goal RMSE per skill, oracle against extracted parts
    (``archive/goal_prediction-<parts>/results.json``)."""
    per = {p: _per_skill(archive, f"goal_prediction-{p}", "rmse_cm") for p in PARTS}
    skills = [v for (prior, v) in per["oracle"] if prior == "ground_truth" and v != "overall"]
    lines = [f"Ground truth's goal RMSE per skill (cm; `{archive}`):", "",
             "| parts | " + " | ".join(skills) + " | overall |",
             "|---|" + "---|" * (len(skills) + 1)]
    for p in PARTS:
        lines.append(f"| {p} | " + " | ".join(
            f"{per[p][('ground_truth', s)]:.2f}" for s in [*skills, "overall"]) + " |")
    return "\n".join(lines)


def _scores(s: Mapping) -> str:
    return f"{_pct(s['precision'])} / {_pct(s['recall'])}"


def render_diagnose(archive: Path) -> str:
    """The meta prior's diagnosis (``archive/<parts>/summary.json`` and ``analyses.json``)."""
    found = [p for p in PARTS if (archive / p / "analyses.json").is_file()]
    if "oracle" not in found:
        raise FileNotFoundError(f"{archive / 'oracle' / 'analyses.json'} is missing")
    a = {p: _load(archive / p / "analyses.json") for p in found}
    s = {p: _load(archive / p / "summary.json") for p in found}
    o = a["oracle"]

    def both(key: str, fmt=_scores) -> str:
        out = fmt(s["oracle"][key])
        return out + (f" ({fmt(s['extracted'][key])} extracted)" if "extracted" in s else "")

    pooled = o["scores"]["meta_prior_alone"]
    pairs = pooled["tp"] + pooled["fp"] + pooled["fn"] + pooled["tn"]
    relevant = (pooled["tp"] + pooled["fn"]) / pairs
    causes = o["false_positive_causes"]["prior_alone"]
    n_fp = sum(causes.values())
    relatives = n_fp - causes["none"]
    aligned = o["groups"]["by_attribute"]["aligned"]["aligned"]["share_of_prior_fp"]
    whole = o["groups"]["by_attribute"]["part"]["whole"]["share_of_prior_fp"]
    gap = o["twins"]["median_gap_over_pooled_std"]
    same = [k.split()[0].replace("phi", "ϕ") for k, v in gap.items() if v == 0]
    far = {k.split()[0].replace("phi", "ϕ"): v for k, v in gap.items() if v > 0}
    auc = {k: v["auc"] for k, v in o["ranking"].items()}
    low = min(auc, key=auc.get)
    rest = [v for k, v in auc.items() if k != low]
    topk = statistics.mean(v["precision_at_k"] for v in o["ranking"].values())
    step = o["data_step"]["prior_selected_irrelevant"]
    offsets = o["base_rate_offset"].values()
    corr = o["twins"]["values_abs_corr_across_demos"]
    lines = [
        f"From `{archive}` (seed 0, the benchmark's own trials: its SSVS scores with the meta "
        f"prior are the main job's; {_run_line(archive)}); precision / recall (%), "
        "mean over the trials, oracle parts" + (" (extracted in brackets)" if "extracted" in s
                                               else "") + ":", "",
        f"- the meta prior alone (p > 0.5) {both('meta_prior_alone')}, SSVS with it "
        f"{both('meta_ssvs')}, SSVS with the uniform prior {both('uniform_ssvs')}; the prior "
        f"alone and SSVS agree on {_pct(o['scores']['ssvs_agrees_with_prior_alone'])} % of the "
        f"pairs; SSVS vetoes {step['vetoed']} of the prior's {step['pairs']} false positives "
        f"(posterior − prior {step['mean_post_minus_prior']:+.3f} on average over them);",
        f"- the prior selects {_pct((pooled['tp'] + pooled['fp']) / pairs)} % of all pairs "
        f"against {_pct(relevant)} % relevant; {_pct(aligned)} % of its false positives are "
        f"aligned with the component, {_pct(whole)} % are whole parts, and "
        f"{_pct(relatives / n_fp, 0)} % are a relative of a relevant feature in the same trial "
        f"and component (its whole/affordance twin {causes['part_twin']}, its pos/len sibling "
        f"{causes['kind_sibling']}, the twin's sibling {causes['twin_sibling']} of {n_fp});",
        f"- twins share {', '.join(same)} exactly and differ by "
        + ", ".join(f"{v:.2g} ({k})" for k, v in far.items())
        + f" of the pooled spread (median); their values correlate at |r| = "
        f"{corr['median']:.3f} (median of {corr['n']}) across the demos;",
        f"- the prior ranks well: AUC {min(rest):.2f}–{max(rest):.2f} ({low} {auc[low]:.2f}), "
        f"but its precision among its top k (k = the skill's relevant pairs) is {topk:.2f} "
        "on average over the skills;",
        f"- refitted without the ridge (the paper's plain IRLS, repetition 0), the priors move "
        f"by at most {o['ridge_check']['max_abs_prior_change_at_ridge_0']:.3f}"
        + (f" ({len(o['ridge_check']['failed'])} fits failed)" if o["ridge_check"]["failed"]
           else "; every fit converged") + ";",
        f"- the base-rate correction (offsets {min(offsets):.2f} to {max(offsets):.2f}), the "
        f"same θ through SSVS: {both('diagnostic_base_rate_ssvs')}.",
    ]
    return "\n".join(lines)


def _trials(archive: Path, seeds: Sequence[int]) -> list[dict]:
    rows = []
    for s in seeds:
        path = archive / f"seed{s}" / "trials.csv"
        if not path.is_file():
            raise FileNotFoundError(f"{path} is missing")
        with open(path, newline="", encoding="utf-8") as f:
            rows += [{**r, "seed": s} for r in csv.DictReader(f)]
    return rows


def _outcomes(rows: Sequence[Mapping], name: str) -> dict[tuple, bool]:
    """(seed, task, execution, skill) → success, for one prior or control."""
    return {(r["seed"], r["task"], r["execution"], r["skill"]): float(r["success"]) == 1.0
            for r in rows if r["prior"] == name}


def _corr(x: Sequence[float], y: Sequence[float]) -> tuple[float, float]:
    """(Pearson r, least-squares slope of y on x)."""
    mx, my = statistics.mean(x), statistics.mean(y)
    sxy = sum((a - mx) * (b - my) for a, b in zip(x, y, strict=True))
    sxx, syy = sum((a - mx) ** 2 for a in x), sum((b - my) ** 2 for b in y)
    return sxy / math.sqrt(sxx * syy), sxy / sxx


def render_seeds_summary(archive: Path) -> str:
    """The three seeds' figures the page's prose needs (``archive/seeds.json`` and each
    seed's ``trials.csv``): overall success per prior and control, the controls' failures and
    passes, the learned priors' paired differences and tilt's edge slide against its goal's
    y error."""
    from skillprior.reports.paper import PAPER

    table = _load(archive / "seeds.json")
    agg, states = table["aggregate"], table["seeds"]
    seeds = agg["seeds"]
    first = states[0]["summary"]
    priors, controls = first["priors"], first["controls"]
    per_seed = first[priors[0]]["n_executions"]
    n = per_seed * len(seeds)
    skills = [k for k in first[priors[0]]["success"] if k != "overall"]
    per_skill = n // len(skills)

    def failed(name: str) -> int:
        return sum(sum(c.values()) for c in agg[name]["reasons"].values())

    def overall(name: str) -> str:
        o = agg[name]["overall"]
        return f"{_pct(o['mean'])} ± {_pct(o['sd'])} %"

    def by_seed(name: str) -> str:
        return ", ".join(_pct(s["summary"][name]["success"]["overall"]) for s in states)

    lines = [f"From `{archive}` (seeds {', '.join(map(str, seeds))}; {n} executions per prior "
             f"or control, {per_skill} per skill; {_run_line(archive)}):", ""]
    for name in [*priors, *controls]:
        text = f"- {name}: {overall(name)} (per seed {by_seed(name)}"
        text += f"; paper {_pct(PAPER['execution_success'])} %)" if name == "meta" else ")"
        k = failed(name)
        if name in controls:
            text += f"; it fails {k} of {n}"
            if k and k < n // 2:
                text += " (" + ", ".join(
                    f"{skill}: {', '.join(f'`{r}` {c}' for r, c in sorted(counts.items()))}"
                    for skill, counts in agg[name]["reasons"].items() if counts) + ")"
            passes = {skill: per_skill - sum(agg[name]["reasons"].get(skill, {}).values())
                      for skill in skills}
            passed = {k_: v for k_, v in passes.items() if v}
            if passed and k >= n // 2:
                text += "; it passes " + ", ".join(
                    f"{skill} {v} of {per_skill}" for skill, v in passed.items())
        lines.append(text + ";" if name != controls[-1] else text + ".")
    rows = _trials(archive, seeds)
    base = _outcomes(rows, priors[0])
    lines += ["", f"Paired with {priors[0]} on the same executions (skill by skill):", ""]
    for name in priors[1:]:
        other = _outcomes(rows, name)
        gain = sum(other[key] and not base[key] for key in base)
        loss = sum(base[key] and not other[key] for key in base)
        lines.append(f"- {name} passes {gain} that {priors[0]} fails and fails {loss} that "
                     f"{priors[0]} passes;" if name != priors[-1] else
                     f"- {name} passes {gain} that {priors[0]} fails and fails {loss} that "
                     f"{priors[0]} passes.")
    learned = [r for r in rows if r["skill"] == "tilt" and r["prior"] in priors
               and r["details"]]
    ys, slides = [], []
    for r in learned:
        slide = json.loads(r["details"]).get("edge_slide")
        if slide is not None:
            ys.append(abs(json.loads(r["goal_error_cm"])[1]))
            slides.append(100 * slide)
    truth = [json.loads(r["details"]).get("edge_slide") for r in rows
             if r["skill"] == "tilt" and r["prior"] == "ground_truth" and r["details"]]
    if len(ys) > 2:
        r_, slope = _corr(ys, slides)
        lines += ["", f"Tilt: over the learned priors' {len(ys)} executions the box's edge "
                      f"slid {slope:.2f} cm per cm of the learned goal's y error (|y|, r = "
                      f"{r_:.2f}); the ground truth's edge slid at most "
                      f"{1000 * max(t for t in truth if t is not None):.1f} mm."]
    return "\n".join(lines)


def render_directions(archive: Path) -> str:
    """The direction sweep's table (``archive/sabotage_directions.md``) under a line naming
    its run (``archive/sweep.json``, ``archive/run.json``)."""
    sweep = _load(archive / "sweep.json")
    table = archive / "sabotage_directions.md"
    if not table.is_file():
        raise FileNotFoundError(f"{table} is missing")
    wall = sweep.get("wall_s") or {}
    total = wall.get("total") if isinstance(wall, Mapping) else wall
    head = (f"From `{archive}` (seed 0, {sweep['executions']} executions per skill and "
            f"direction; {_run_line(archive)}"
            + (f", {total:.0f} s" if total else "") + "):")
    return "\n".join([head, "", table.read_text().strip()])


def archive_guards(runs: Sequence[Path], dst: Path = GUARDS) -> Path:
    """Copy goal_prediction runs with a guard on (each aggregated by ``python -m
    skillprior.apps.results <run>``) into ``dst/<parts>-<guard>/results.json`` (its goal
    RMSE rows and the guard's override)."""
    import yaml

    spans, commands = [], []
    for run in runs:
        metrics = json.loads((run / "metrics.json").read_text())
        if metrics.get("status") != "complete":
            raise ValueError(f"{run}: the run is not complete")
        overrides = yaml.safe_load((run / ".hydra" / "overrides.yaml").read_text()) or []
        given = dict(o.split("=", 1) for o in overrides)
        guards = [k for k in GUARD_KEYS if k in given]
        if len(guards) != 1:
            raise ValueError(f"{run}: one guard expected among its overrides, got {guards}")
        key = guards[0].split(".")[-1]
        agg = _load(run / "aggregate" / "results.json")
        _write_json(dst / f"{given.get('parts', 'oracle')}-{key}" / "results.json",
                    {"experiment": agg["experiment"], "unit": agg["unit"],
                     "guard": f"{key}={given[guards[0]]}",
                     "note": "the aggregate's goal RMSE rows (metric rmse_cm) only",
                     "rows": [r for r in agg["rows"] if r["metric"] == "rmse_cm"]})
        spans.append((metrics["started"], metrics["finished"]))
        commands.append(_experiment_command(run))
    _run_json(dst, _span([s[0] for s in spans], [s[1] for s in spans]), "; ".join(commands),
              data_dir=MAIN_JOB_FILES)
    return dst


def render_guards(archive: Path) -> str:
    """The ground truth's goal RMSE per skill without a guard (the main job's
    ``goal_prediction-<parts>``) and with each (``archive/<parts>-<guard>/results.json``)."""
    runs = sorted(p.parent.name for p in archive.glob("*/results.json"))
    if not runs:
        raise FileNotFoundError(f"{archive}: no <parts>-<guard>/results.json in it")
    rows = []
    for parts in PARTS:
        rows.append((parts, "none", _per_skill(MAIN_JOB, f"goal_prediction-{parts}",
                                               "rmse_cm")))
        for name in runs:
            if name.startswith(f"{parts}-"):
                guard = _load(archive / name / "results.json")["guard"]
                rows.append((parts, f"`{guard}`", _per_skill(archive, name, "rmse_cm")))
    skills = [v for (prior, v) in rows[0][2] if prior == "ground_truth" and v != "overall"]
    lines = [f"Ground truth's goal RMSE per skill (cm; no guard: `{MAIN_JOB}`, the guards: "
             f"`{archive}`, the same seed and trials; {_run_line(archive)}):", "",
             "| parts | guard | " + " | ".join(skills) + " | overall |",
             "|---|---|" + "---|" * (len(skills) + 1)]
    for parts, guard, per in rows:
        lines.append(f"| {parts} | {guard} | " + " | ".join(
            f"{per[('ground_truth', s)]:.2f}" for s in [*skills, "overall"]) + " |")
    return "\n".join(lines)


def archive_curriculum(run: Path, dst: Path = CURRICULUM) -> Path:
    """Copy an ``experiment=curriculum`` run's ``summary.json`` and its curve (``curve.json``:
    settings, orders, scores by the number of earlier skills, per skill) into ``dst``."""
    metrics = _load(run / "metrics.json")
    if metrics.get("status") != "complete" or metrics.get("experiment") != "curriculum":
        raise ValueError(f"{run}: not a complete curriculum run")
    _copy(run / "summary.json", dst / "summary.json")
    _write_json(dst / "curve.json", {k: metrics[k] for k in
                                     ("settings", "orders", "by_n_earlier", "per_skill")})
    _run_json(dst, _span([metrics["started"]], [metrics["finished"]]), _experiment_command(run),
              data_dir=MAIN_JOB_FILES, wall_s=metrics["wall_s"])
    return dst


def render_curriculum(archive: Path) -> str:
    """The curriculum's trial means (``archive/summary.json``) and its first and last step
    (``archive/curve.json``)."""
    summary, curve = _load(archive / "summary.json"), _load(archive / "curve.json")
    info = _load(archive / "run.json")
    meta, uni = summary["meta"], summary["uniform"]
    steps = curve["by_n_earlier"]["meta"]
    first, last = steps[0], steps[-1]
    calibration = curve["settings"]["meta"].get("calibration", "none")
    return (f"From `{archive}` (seed 0, {curve['settings']['repetitions']} random orders, "
            f"N = {curve['settings']['n_demos']}, the meta prior with calibration "
            f"`{calibration}`; {_run_line(archive)}, {info['wall_s']:.0f} s): meta recall / "
            f"precision {_scores_rp(meta)} %, the uniform prior (the pool's relevant fraction) "
            f"{_scores_rp(uni)} %; accuracies {_pct(meta['accuracy'])} and "
            f"{_pct(uni['accuracy'])} % against {_pct(meta['accuracy_none'])} % for selecting "
            f"nothing. The meta prior's recall / precision with {first['n_earlier']} earlier "
            f"skills {_scores_rp(first)} %, with {last['n_earlier']} {_scores_rp(last)} %.")


def _scores_rp(s: Mapping) -> str:
    return f"{_pct(s['recall'])} / {_pct(s['precision'])}"


def render_shuffled(archive: Path) -> str:
    """The shuffled-label control (``scripts/shuffled_labels.py``'s
    ``archive/shuffled_labels.json``), and whether its true-label run is the main job's."""
    result, info = _load(archive / "shuffled_labels.json"), _load(archive / "run.json")
    true, shuffled = result["true"], result["shuffled"]["meta"]
    settings = result["settings"]
    main = _load(MAIN_JOB / "metrics.json")["results"].get(
        f"feature_selection/{settings['parts']}", {}).get("meta", {})
    same = all(math.isclose(main.get(k, math.nan), true["meta"][k], abs_tol=1e-9)
               for k in ("precision", "recall"))
    return (f"From `{archive}` ({settings['parts']} parts, seed {settings['seed']}, "
            f"{settings['repetitions']} repetitions, N = {settings['n_demos']}; "
            f"{_run_line(archive)}, {info['wall_s']:.0f} s"
            + (f"; the true labels' run is the main job's, `{MAIN_JOB}`" if same else "")
            + f"): recall / precision of the meta prior learned from shuffled labels "
            f"{_scores_rp(shuffled)} %, from the true labels {_scores_rp(true['meta'])} %, "
            f"the uniform prior {_scores_rp(true['uniform'])} %.")


def archive_refinement(run: Path, dst: Path = REFINEMENT) -> Path:
    """Copy an ``experiment=refinement`` run's ``summary.json`` and, per skill, its held-out
    successes before and after, the search's executions and whether the refined skill was kept
    (``per_skill.json``) into ``dst``."""
    metrics = _load(run / "metrics.json")
    if metrics.get("status") != "complete" or metrics.get("experiment") != "refinement":
        raise ValueError(f"{run}: not a complete refinement run")
    _copy(run / "summary.json", dst / "summary.json")
    rows = metrics["evaluation_trials"]
    per_skill = {}
    for skill, rec in metrics["per_skill"].items():
        done = {ph: [r for r in rows if r["skill"] == skill and r["phase"] == ph]
                for ph in ("before", "after")}
        per_skill[skill] = {
            "task": done["before"][0]["task"],
            **{ph: {"successes": int(sum(r["success"] for r in v)), "executions": len(v)}
               for ph, v in done.items()},
            "accepted": bool(rec["accepted"]), "search_executions": int(rec["executions"])}
    settings = metrics["settings"]
    _write_json(dst / "per_skill.json", {"prior": next(iter(settings["prior"])),
                                         "parts": settings["parts"], "seed": settings["seed"],
                                         "refinement": settings["refinement"],
                                         "skills": per_skill})
    _run_json(dst, _span([metrics["started"]], [metrics["finished"]]), _experiment_command(run),
              data_dir=MAIN_JOB_FILES, wall_s=metrics["wall_s"])
    return dst


def render_refinement(archive: Path) -> str:
    """Per skill, held-out successes before / after refinement and whether the refined skill
    was kept (``archive/per_skill.json``), with the totals and the run's line."""
    table, info = _load(archive / "per_skill.json"), _load(archive / "run.json")
    skills = table["skills"]
    cfg = table["refinement"]
    lines = ["| skill | task | unrefined | refined | refined skill kept | search executions |",
             "|---|---|---|---|---|---|"]
    for skill, r in skills.items():
        b, a = r["before"], r["after"]
        lines.append(f"| {skill} | {r['task']} | {b['successes']}/{b['executions']} | "
                     f"{a['successes']}/{a['executions']} | {'yes' if r['accepted'] else 'no'} "
                     f"| {r['search_executions']} |")
    before = sum(r["before"]["successes"] for r in skills.values())
    after = sum(r["after"]["successes"] for r in skills.values())
    n = sum(r["before"]["executions"] for r in skills.values())
    kept = sum(r["accepted"] for r in skills.values())
    return (f"From `{archive}` (seed {table['seed']}, prior `{table['prior']}`, "
            f"{table['parts']} parts, {cfg['population']} candidates × {cfg['generations']} "
            f"generations, {cfg['evaluations']} held-out scenes per task; "
            f"{_run_line(archive)}, {info['wall_s'] / 60:.0f} min):\n\n" + "\n".join(lines)
            + f"\n\nHeld-out successes: {before}/{n} unrefined, {after}/{n} refined; the "
            f"refined skill was kept for {kept} of {len(skills)} skills.")


def _execution_results(archive: Path) -> str:
    """``scripts/readme_results.py``'s execution block read from ``archive``, citing it (the
    table names the folder it was collected in)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    try:
        import readme_results
    finally:
        sys.path.pop(0)
    text = readme_results.render_execution(archive)
    return re.sub(r"(\), from )`[^`]*`", lambda m: f"{m.group(1)}`{archive}`", text, count=1)


DOC_BLOCKS = [(PAGE, "main-job-priors", render_main_job, MAIN_JOB),
              (PAGE, "goal-skills", render_goal_skills, MAIN_JOB),
              (PAGE, "goal-guards", render_guards, GUARDS),
              (PAGE, "diagnose-meta", render_diagnose, DIAGNOSE),
              (PAGE, "execution-seeds-summary", render_seeds_summary, SEEDS),
              (PAGE, "sabotage-directions", render_directions, DIRECTIONS),
              (PAGE, "curriculum", render_curriculum, CURRICULUM),
              (PAGE, "shuffled-labels", render_shuffled, SHUFFLED),
              (PAGE, "refinement", render_refinement, REFINEMENT)]
"""The experiments page's blocks this script writes, for ``scripts/docs_blocks.py``."""


# ---------------------------------------------------------------------------------- the page
def replace_block(text: str, name: str, body: str) -> str:
    """``text`` with block ``name``'s content (between ``<!-- name:begin -->`` and
    ``<!-- name:end -->``, each exactly once) replaced by ``body`` (given without them)."""
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f"the page needs exactly one {begin} … {end} block")
    body = body.strip("\n")
    if body.startswith(begin) and body.endswith(end):
        body = body[len(begin):len(body) - len(end)].strip("\n")
    head, rest = text.split(begin)
    return f"{head}{begin}\n{body}\n{end}{rest.split(end, 1)[1]}"


def rendered_page(root: Path, page: Path = PAGE) -> str:
    """``page``'s text with every block of :data:`DOC_BLOCKS` and its execution table
    rewritten from the archives under ``root``."""
    text = (root / page).read_text(encoding="utf-8")
    before = Path.cwd()
    os.chdir(root)  # the archives are cited repository-relative
    try:
        for p, name, render, archive in DOC_BLOCKS:
            if p == page:
                text = replace_block(text, name, render(archive))
        text = replace_block(text, "execution-results", _execution_results(SEEDS))
    finally:
        os.chdir(before)
    return text


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if a block of the page would change")
    parser.add_argument("--archive-seeds", type=Path, metavar="ROOT",
                        help=f"first copy an execution_seeds root into {SEEDS}")
    parser.add_argument("--archive-diagnose", type=Path, nargs="+", metavar="RUN",
                        help=f"first copy diagnose_meta runs (one per parts) into {DIAGNOSE}")
    parser.add_argument("--archive-guards", type=Path, nargs="+", metavar="RUN",
                        help=f"first copy goal_prediction runs with a guard into {GUARDS}")
    parser.add_argument("--archive-curriculum", type=Path, metavar="RUN",
                        help=f"first copy an experiment=curriculum run into {CURRICULUM}")
    parser.add_argument("--archive-directions", type=Path, metavar="RUN",
                        help="first copy an execution run with "
                             f"experiment.sabotage_directions=true into {DIRECTIONS}")
    parser.add_argument("--archive-refinement", type=Path, metavar="RUN",
                        help=f"first copy an experiment=refinement run into {REFINEMENT}")
    args = parser.parse_args(argv)
    root = Path(__file__).resolve().parents[1]
    try:
        if args.archive_seeds:
            print(f"{archive_seeds(args.archive_seeds, root / SEEDS)}: from {args.archive_seeds}")
        if args.archive_diagnose:
            print(f"{archive_diagnose(args.archive_diagnose, root / DIAGNOSE)}")
        if args.archive_guards:
            print(f"{archive_guards(args.archive_guards, root / GUARDS)}")
        if args.archive_curriculum:
            print(f"{archive_curriculum(args.archive_curriculum, root / CURRICULUM)}")
        if args.archive_refinement:
            print(f"{archive_refinement(args.archive_refinement, root / REFINEMENT)}")
        if args.archive_directions:
            print(f"{archive_directions(args.archive_directions, root / DIRECTIONS)}")
        text = rendered_page(root)
    except (FileNotFoundError, ValueError, KeyError) as err:
        print(f"experiments_page: {err}", file=sys.stderr)
        return 2
    path = root / PAGE
    if text == path.read_text(encoding="utf-8"):
        print(f"{PAGE}: unchanged")
        return 0
    if args.check:
        print(f"experiments_page: {PAGE} would change", file=sys.stderr)
        return 1
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    print(f"{PAGE}: blocks rewritten")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The main job: the whole pipeline on the simulated PR2 world, at the paper's scale.

    python -m skillprior.apps.pipeline                     # what `make run` runs
    (conf/pipeline.yaml)
    python -m skillprior.apps.pipeline parts=[oracle] experiments=[feature_selection]

1. Demonstrations: the six tasks' files in ``data_dir`` (15 demos each) are reused when they are
   valid task files made with ``seed`` and the ``sim`` settings (``conf/sim/``); the others are
   generated (SAPIEN, about 3 min for all).
2. Parts: extracted from the demonstrations and scored against the ground truth
   (:func:`skillprior.perception.evaluate.evaluate`; Fig. 5-like PNGs in ``parts/``).
3. The experiments (feature selection, goal prediction), each with extracted and oracle parts,
   through the experiment app's own configs (``conf/experiment/``), one run directory each.
   The job reads each task file once (stage 1) and computes each kind of parts' skills once
   for both experiments (:func:`skillprior.learn.task_skills.loaded_once`), and runs SSVS with
   ``progress=false``: every sweep in one compiled call instead of Pyro's per-sweep loop, the
   same draws (``overrides=[progress=true]`` brings the progress bars back).
4. Per experiment run, its aggregate (CSV, Markdown, the paper's bar charts as PNGs) in
   ``<run>/aggregate/``; then one results table next to the paper's numbers (``results.md``,
   which ``scripts/readme_results.py`` copies into the README): each accuracy beside the
   accuracy of selecting nothing, the priors' power (posterior − prior) and the world's
   structure (parts per scene, M, relevant fraction) under the feature-selection table. The
   last stdout line is one JSON object with the results and the wall time of each stage
   (``timings_s``).

The console stays short (under 40 lines besides progress bars): the stages' warnings (one per
rule term that labels nothing, per object without parts, ...) are collected
(:class:`skillprior.runs.console.WarningLog`) into one line per task, the full list in
``<run dir>/warnings.log`` and the job's log (``<run dir>/pipeline.log``); the INFO log lines go
to the job's log only; the results table is shown without its notes (``results.md`` has them).
"""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path

log = logging.getLogger(__name__)

TITLES = {"feature_selection": "Feature selection (Figs. 8–10)",
          "goal_prediction": "Goal prediction (Fig. 11)"}


def ensure_task_files(data_dir, seed: int, tasks=None, sim=None,
                      progress: bool = True) -> dict[str, Path]:
    """task → file: reuse valid files made with the same seed and ``sim`` settings (a
    ``conf/sim/`` config; None: the defaults) and valid files the simulator did not make (other
    data, e.g. a real robot's, is never overwritten); generate the rest. A file that is not a
    valid task file is kept as ``<task>.invalid.h5`` before its task is generated."""
    from skillprior.apps.generate import perceive
    from skillprior.data.task_file import DatasetError, write_task
    from skillprior.learn.task_skills import read_task_file
    from skillprior.sim.tasks import TASK_NAMES
    from skillprior.sim.teach.generate import generate_task, made_with, sim_settings, simulated

    data_dir = Path(data_dir)
    settings = sim_settings(sim)
    files = {}
    for task in tasks or TASK_NAMES:
        path = data_dir / f"{task}.h5"
        data = None
        if path.is_file():
            try:
                data = read_task_file(path)  # read once inside experiments.data.loaded_once
            except DatasetError as err:
                kept = path.with_name(f"{task}.invalid.h5")
                log.warning("%s is not a valid task file (%s); kept as %s", path, err, kept)
                os.replace(path, kept)
        if data is not None and not simulated(data):
            log.info("reusing %s (not made by the simulator: used as it is)", path)
        elif data is not None and made_with(data, seed, settings):
            log.info("reusing %s", path)
        else:
            log.info("generating %s (seed %d)", path, seed)
            write_task(path, generate_task(task, seed, progress=progress, perception=perceive,
                                           **settings))
        files[task] = path
    return files


def _shown(path: Path) -> str:
    """``path`` relative to the working directory when inside it (for tables a person reads)."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def world_lines(summaries: dict) -> str:
    """Markdown: the world's structure per kind of parts (the feature-selection summaries'
    ``world``) beside the paper's; empty if no summary has one.

    ``summaries``: parts → a feature-selection summary."""
    from skillprior.reports.paper import PAPER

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
    from skillprior.reports.results import comparison_table

    sections = []
    for experiment in dict.fromkeys(e for e, _ in aggregates):
        by_parts = {p: found for (e, p), found in aggregates.items() if e == experiment}
        section = (f"#### {TITLES.get(experiment, experiment)}\n\n"
                   + comparison_table(experiment, by_parts))
        world = world_lines({p: s for (e, p), s in (summaries or {}).items()
                             if e == experiment})
        sections.append(section + ("\n" + world if world else ""))
    return "\n".join(sections)


def _print_lines(lines) -> None:
    for line in lines:
        print(line, flush=True)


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


def _stages(cfg, run_dir: Path, caught, compose) -> tuple[str, dict]:
    """The main job's stages, each inside a ``caught`` stage (:class:`WarningLog`); returns the
    results table (markdown, also written to ``results.md``) and the summary (``metrics.json``,
    the last stdout line)."""
    from skillprior.learn.task_skills import loaded_once

    with loaded_once():  # the task files read, and each kind of parts' skills computed, once
        return _run_stages(cfg, run_dir, caught, compose)


def _run_stages(cfg, run_dir: Path, caught, compose) -> tuple[str, dict]:
    from skillprior.experiments.runner import run_experiment
    from skillprior.perception.evaluate import evaluate
    from skillprior.reports.results import aggregate
    from skillprior.runs.folders import write_json_atomic, write_text_atomic

    timings = {}
    start = begin = time.perf_counter()
    with caught.stage("demonstrations"):
        ensure_task_files(cfg.data_dir, int(cfg.seed), sim=cfg.sim)
    timings["demonstrations_s"] = time.perf_counter() - start

    start = time.perf_counter()
    with caught.stage("parts"):
        parts = evaluate(cfg.data_dir, run_dir / "parts")
    timings["parts_s"] = time.perf_counter() - start
    iou = parts["mean_part_iou"]
    print(f"part extraction: mean IoU {'none' if iou is None else f'{iou:.2f}'}, "
          "mode number of parts "
          f"{100 * parts['mode_parts_fraction']:.1f} % of object instances", flush=True)

    results, aggregates = {}, {}
    for experiment in cfg.experiments:
        for part_mode in cfg.parts:
            # progress=false: SSVS without Pyro's per-sweep loop (the same draws)
            overrides = [f"experiment={experiment}", f"parts={part_mode}",
                         f"data_dir={cfg.data_dir}", f"seed={cfg.seed}", "progress=false",
                         *list(cfg.overrides)]
            exp_cfg = compose(config_name="experiment", overrides=overrides)
            exp_dir = run_dir / f"{experiment}-{part_mode}"
            start = time.perf_counter()
            with caught.stage(f"{experiment} ({part_mode} parts)"):
                metrics, _ = run_experiment(exp_cfg, exp_dir)
            timings[f"{experiment}-{part_mode}_s"] = time.perf_counter() - start
            results[(experiment, part_mode)] = metrics["summary"]
            aggregates[(experiment, part_mode)] = (aggregate(exp_dir), _shown(exp_dir))
            print(f"{experiment} ({part_mode} parts) done in "
                  f"{timings[f'{experiment}-{part_mode}_s']:.0f} s; charts in "
                  f"{exp_dir / 'aggregate'}", flush=True)
    timings["total_s"] = time.perf_counter() - begin

    table = results_table(aggregates, results)
    write_text_atomic(run_dir / "results.md", table + "\n")
    summary = {"parts": {k: parts[k] for k in ("mean_part_iou", "mode_parts_fraction")},
               "results": {f"{e}/{p}": s for (e, p), s in results.items()},
               "timings_s": timings, "run_dir": str(run_dir)}
    write_json_atomic(run_dir / "metrics.json", summary)
    return table, summary


def main() -> None:
    import hydra
    from hydra.core.hydra_config import HydraConfig

    import skillprior.experiments.runner  # noqa: F401  (its filter of Hydra's schema-matching
    # notice must be in force before Hydra composes this job's config, not only the experiments')

    @hydra.main(config_path="../../conf", config_name="pipeline", version_base="1.3")
    def app(cfg) -> None:
        from skillprior.runs.console import WarningLog, quiet_console
        from skillprior.sim.tasks import TASK_NAMES, get_task

        run_dir = Path(HydraConfig.get().runtime.output_dir)
        caught = WarningLog(run_dir, {t: get_task(t).skills for t in TASK_NAMES})
        with quiet_console():  # INFO lines in the job's log only
            try:
                table, summary = _stages(cfg, run_dir, caught, hydra.compose)
            except BaseException:
                _print_lines(caught.summary())
                raise
        _print_lines(caught.summary())
        print("\n" + console_table(table) + f"\n(with the notes: {_shown(run_dir)}/results.md)\n")
        print(json.dumps(summary, allow_nan=False))

    app()


if __name__ == "__main__":
    main()

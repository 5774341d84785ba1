"""The main job's stages (:mod:`skillprior.apps.pipeline`, ``conf/pipeline.yaml``), each inside
a stage of the job's :class:`~skillprior.runs.console.WarningLog`:

1. demonstrations: the task files made or reused (the app's ``ensure_task_files``): those of
   ``task.tasks`` (the ``task`` group, default the six; a plug-in with
   ``task=my_lab.tasks:StackTask``) and the six built-in tasks' (the experiments' pool);
2. parts: extracted from the demonstrations and scored (:func:`skillprior.perception.evaluate`);
3. per experiment and kind of parts (``parts``; the execution experiment's:
   ``execution_parts``), the experiment app's config composed (with the job's own ``task``
   overrides) and run into
   ``<run dir>/<experiment>-<parts>`` (:func:`skillprior.experiments.runner.run_experiment`;
   ``overrides`` for every experiment, ``execution_overrides`` after them for the execution),
   then aggregated (``<run>/aggregate/``);
4. the results table (``results.md``) and the summary (``metrics.json``, with each stage's wall
   time in ``timings_s``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from skillprior.sim.tasks import TASK_NAMES
from skillprior.sim.tasks.registry import resolve_config_tasks


def _task_overrides() -> list[str]:
    """The job's own ``task=...`` and ``task.<key>=...`` overrides (as given), for the
    experiment configs it composes; none outside a Hydra job."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return []
    out = []
    for o in HydraConfig.get().overrides.task:
        key = o.split("=", 1)[0].lstrip("+~")
        if key == "task" or key.startswith("task."):
            out.append(o)
    return out


EXECUTION = "execution"
"""The experiment whose kinds of parts are ``execution_parts`` (PhysX executions: the costly
stage), not ``parts``."""


def experiment_parts(cfg, experiment: str) -> list[str]:
    """The kinds of parts ``experiment`` runs with in the main job: ``cfg.execution_parts`` for
    the execution experiment (default ``cfg.parts``), ``cfg.parts`` for the others."""
    if experiment == EXECUTION and cfg.get("execution_parts") is not None:
        return list(cfg.execution_parts)
    return list(cfg.parts)


def run_stages(cfg, run_dir: Path, caught, compose, ensure_task_files: Callable
               ) -> tuple[str, dict]:
    """The main job's stages, each inside a ``caught`` stage (:class:`WarningLog`); returns the
    results table (markdown, also written to ``results.md``) and the summary (``metrics.json``,
    the last stdout line). ``compose``: Hydra's; ``ensure_task_files(data_dir, seed, tasks=,
    sim=, perception_truth=)`` makes or reuses the task files."""
    from skillprior.learn.task_skills import loaded_once

    with loaded_once():  # the task files read, and each kind of parts' skills computed, once
        return _run_stages(cfg, run_dir, caught, compose, ensure_task_files)


def _run_stages(cfg, run_dir: Path, caught, compose, ensure_task_files: Callable
                ) -> tuple[str, dict]:
    from skillprior.experiments.runner import run_experiment
    from skillprior.perception.evaluate import evaluate
    from skillprior.reports.pipeline import results_table
    from skillprior.reports.results import aggregate
    from skillprior.runs.console import shown_path
    from skillprior.runs.folders import write_json_atomic, write_text_atomic

    timings = {}
    start = begin = time.perf_counter()
    tasks = list(resolve_config_tasks(cfg.get("task") or {})) or list(TASK_NAMES)
    with caught.stage("demonstrations"):
        ensure_task_files(cfg.data_dir, int(cfg.seed), tasks=list(dict.fromkeys(
            [*tasks, *TASK_NAMES])), sim=cfg.sim,
            perception_truth=cfg.get("perception_truth", False))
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
        for part_mode in experiment_parts(cfg, experiment):
            # progress=false: SSVS without Pyro's per-sweep loop (the same draws)
            overrides = [f"experiment={experiment}", f"parts={part_mode}",
                         f"data_dir={cfg.data_dir}", f"seed={cfg.seed}", "progress=false",
                         *_task_overrides(), *list(cfg.overrides)]
            if experiment == EXECUTION:
                overrides += list(cfg.get("execution_overrides") or [])
            exp_cfg = compose(config_name="experiment", overrides=overrides)
            exp_dir = run_dir / f"{experiment}-{part_mode}"
            start = time.perf_counter()
            with caught.stage(f"{experiment} ({part_mode} parts)"):
                metrics, _ = run_experiment(exp_cfg, exp_dir)
            timings[f"{experiment}-{part_mode}_s"] = time.perf_counter() - start
            results[(experiment, part_mode)] = metrics["summary"]
            aggregates[(experiment, part_mode)] = (aggregate(exp_dir), shown_path(exp_dir))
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

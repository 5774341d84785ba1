"""The main job: the whole pipeline on the simulated PR2 world, at the paper's scale (its stages:
:mod:`skillprior.experiments.pipeline`; its table: :mod:`skillprior.reports.pipeline`).

    python -m skillprior.apps.pipeline                     # what `make run` runs
    (conf/pipeline.yaml)
    python -m skillprior.apps.pipeline parts=[oracle] experiments=[feature_selection]
    python -m skillprior.apps.pipeline "execution_overrides=['experiment.executions=1']"

1. Demonstrations: the files of ``task.tasks`` (the ``task`` group: the six by default, or a
   plug-in, ``task=my_lab.tasks:StackTask``; docs/tasks.md) and the six tasks' files in
   ``data_dir`` (15 demos each) are reused when they are
   valid task files made with ``seed``, the ``sim`` settings (``conf/sim/``) and perceived in
   the mode ``perception_truth`` asks for (default false: truth-free, as a real robot); the
   others are generated (SAPIEN, about 8 min for all on 2 cores; 3 min with
   ``perception_truth=true``).
2. Parts: extracted from the demonstrations and scored against the ground truth
   (:func:`skillprior.perception.evaluate.evaluate`; Fig. 5-like PNGs in ``parts/``).
3. The experiments (feature selection, goal prediction), each with extracted and oracle parts,
   through the experiment app's own configs (``conf/experiment/``), one run directory each.
   The job reads each task file once (stage 1) and computes each kind of parts' skills once
   for both experiments (:func:`skillprior.learn.task_skills.loaded_once`), and runs SSVS with
   ``progress=false``: every sweep in one compiled call instead of Pyro's per-sweep loop, the
   same draws (``overrides=[progress=true]`` brings the progress bars back). Then the
   execution experiment (``conf/experiment/execution.yaml``: every skill learned from all 15
   demos with each prior, executed 3 times in new PhysX scenes beside the ground-truth and
   sabotaged controls) with ``execution_parts`` (extracted, as the paper's robot), its scenes
   in one process per core (``experiment.workers``; the same results as one process).
4. Per experiment run, its aggregate (CSV, Markdown, the paper's bar charts as PNGs) in
   ``<run>/aggregate/``; then one results table next to the paper's numbers (``results.md``,
   which ``scripts/readme_results.py`` copies into the README): each accuracy beside the
   accuracy of selecting nothing, the priors' power (posterior − prior) and the world's
   structure (parts per scene, M, relevant fraction) under the feature-selection table, the
   execution's success per skill and its numbers of executions under its table. The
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
from pathlib import Path

from skillprior.experiments.pipeline import run_stages
from skillprior.runs.task_configs import register as register_task_configs

log = logging.getLogger(__name__)


def ensure_task_files(data_dir, seed: int, tasks=None, sim=None, progress: bool = True,
                      perception_truth: bool = False) -> dict[str, Path]:
    """task → file: reuse valid files made with the same seed and ``sim`` settings (a
    ``conf/sim/`` config; None: the defaults) and perceived in the same mode
    (``perception_truth``: with the simulator's truth, or as a real robot without it), and
    valid files the simulator did not make (other data, e.g. a real robot's, is never
    overwritten); generate the rest. A file that is not a valid task file is kept as
    ``<task>.invalid.h5`` before its task is generated."""
    import functools

    from skillprior.apps.generate import perceive
    from skillprior.data import DatasetError, write_task
    from skillprior.learn.task_skills import read_task_file
    from skillprior.sim.tasks import TASK_NAMES
    from skillprior.sim.teach.generate import (
        check_flag,
        generate_task,
        made_with,
        sim_settings,
        simulated,
    )

    perception_truth = check_flag(perception_truth, "perception_truth")
    data_dir = Path(data_dir)
    settings = sim_settings(sim)
    files = {}
    for task in tasks or TASK_NAMES:
        path = data_dir / f"{task}.h5"
        data = None
        if path.is_file():
            try:
                data = read_task_file(path)  # read once inside learn.task_skills.loaded_once
            except DatasetError as err:
                kept = path.with_name(f"{task}.invalid.h5")
                log.warning("%s is not a valid task file (%s); kept as %s", path, err, kept)
                os.replace(path, kept)
        if data is not None and not simulated(data):
            log.info("reusing %s (not made by the simulator: used as it is)", path)
        elif data is not None and made_with(data, seed, settings, use_truth=perception_truth):
            log.info("reusing %s", path)
        else:
            log.info("generating %s (seed %d, perception %s)", path, seed,
                     "with the simulator's truth" if perception_truth else "truth-free")
            write_task(path, generate_task(
                task, seed, progress=progress,
                perception=functools.partial(perceive, use_truth=perception_truth), **settings))
        files[task] = path
    return files


def main() -> None:
    import hydra
    from hydra.core.hydra_config import HydraConfig

    import skillprior.experiments.runner  # noqa: F401  (its filter of Hydra's schema-matching
    # notice must be in force before Hydra composes this job's config, not only the experiments')

    register_task_configs()  # task=<module>:<Class> for plug-in tasks

    @hydra.main(config_path="pkg://skillprior.conf", config_name="pipeline", version_base="1.3")
    def app(cfg) -> None:
        from skillprior.reports.pipeline import console_table
        from skillprior.runs.console import WarningLog, quiet_console, shown_path
        from skillprior.runs.paths import use_cache_dir
        from skillprior.sim.tasks import TASK_NAMES, get_task

        use_cache_dir(cfg)
        run_dir = Path(HydraConfig.get().runtime.output_dir)
        tasks = dict.fromkeys([*cfg.task.tasks, *TASK_NAMES])
        caught = WarningLog(run_dir, {t: get_task(cfg.task[t].get("spec") or t if t in cfg.task
                                                  else t).skills for t in tasks})
        with quiet_console():  # INFO lines in the job's log only
            try:
                table, summary = run_stages(cfg, run_dir, caught, hydra.compose,
                                            ensure_task_files)
            finally:
                for line in caught.summary():
                    print(line, flush=True)
        print("\n" + console_table(table)
              + f"\n(with the notes: {shown_path(run_dir)}/results.md)\n")
        print(json.dumps(summary, allow_nan=False))

    app()


if __name__ == "__main__":
    main()

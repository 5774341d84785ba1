"""The paper's benchmarks, a curriculum, skill training, and their results — all without Hydra.

Data: :func:`load_skills` reads task files (``skillprior.data.task_file``) into one
:class:`SkillData` per skill (Φ, meta features, ground-truth labels, W̃, start and goal);
``parts="oracle"`` uses the ground-truth parts, ``"extracted"`` is the hook to
``skillprior.perception`` (:mod:`skillprior.learn.task_skills`). :mod:`~.fake` writes small fake
task files with clear relevance (tests, timing, trying things before the simulator's files).

Experiments (each returns a JSON-ready dict with ``summary``, ``per_skill`` and raw ``trials``):

* :func:`run_feature_selection` — paper Sec. V-B, Figs. 8–10 (meta vs uniform prior);
* :func:`run_goal_prediction` — Sec. V-C, Fig. 11 (ground truth, meta, uniform, all features);
* :func:`run_curriculum` — skills one after another, selections feeding the meta prior;
* :func:`run_execution` — paper Sec. V-D: skills learned from all demos, executed in new SAPIEN
  scenes, success per skill (:mod:`skillprior.experiments.execution`);
* :func:`train_skills` — learn and save the skills of task files (``skill.pt`` per skill).

Runs and results: :func:`run_once` (atomic metrics.json, resume, failure.json),
:func:`aggregate` (a sweep's run directories → CSV, Markdown, PNG bar charts; missing and failed
runs listed, partial results marked), :func:`readme_table` (latest numbers beside the paper's).
The Hydra apps are :mod:`skillprior.apps.experiment` and :mod:`skillprior.apps.train`
(logic in :mod:`skillprior.experiments.runner`).
"""

import importlib

_EXPORTS = {
    "PAPER": "reports.paper",
    "PARTS": "learn.task_skills",
    "PriorSpec": "learn.priors",
    "SSVSBatch": "learn.batch",
    "SkillData": "data.skill_data",
    "aggregate": "reports.results",
    "collect": "reports.results",
    "load_skills": "learn.task_skills",
    "read_metrics": "runs.folders",
    "readme_table": "reports.results",
    "regress": "learn.regression",
    "run_curriculum": "experiments.curriculum",
    "run_execution": "experiments.execution",
    "run_feature_selection": "experiments.feature_selection",
    "run_goal_prediction": "experiments.goal_prediction",
    "run_once": "runs.folders",
    "selection_scores": "learn.scores",
    "task_skills": "learn.task_skills",
    "train_skills": "learn.training",
}


def __getattr__(name: str):
    """Lazy re-exports (so that ``python -m skillprior.experiments.<module>`` imports cleanly)."""
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"skillprior.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'skillprior.experiments' has no attribute {name!r}")


__all__ = [
    "PAPER",
    "PARTS",
    "PriorSpec",
    "SSVSBatch",
    "SkillData",
    "aggregate",
    "collect",
    "load_skills",
    "read_metrics",
    "readme_table",
    "regress",
    "run_curriculum",
    "run_execution",
    "run_feature_selection",
    "run_goal_prediction",
    "run_once",
    "selection_scores",
    "task_skills",
    "train_skills",
]

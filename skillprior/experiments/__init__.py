"""The paper's benchmarks and beyond, each returning a JSON-ready dict (``summary``,
``per_skill``, raw ``trials``), all without Hydra:

* :func:`run_feature_selection` — paper Sec. V-B, Figs. 8–10 (meta vs uniform prior);
* :func:`run_goal_prediction` — Sec. V-C, Fig. 11 (ground truth, meta, uniform, all features);
* :func:`run_curriculum` — skills one after another, selections feeding the meta prior;
* :func:`run_execution` — paper Sec. V-D: skills learned from all demos, executed in new SAPIEN
  scenes, success per skill (:mod:`skillprior.experiments.execution`);
* :func:`run_refinement` — executed skills refined by policy search
  (:mod:`skillprior.experiments.refinement`).

:mod:`~.registry` maps ``experiment.name`` to its run function, :mod:`~.runner` runs a
composed config into a run directory (the Hydra apps, :mod:`skillprior.apps.experiment` and
:mod:`skillprior.apps.train`, are thin layers over it), :mod:`~.pipeline` is the main job's
stages. Data (:mod:`skillprior.learn.task_skills`), run folders (:mod:`skillprior.runs`) and
reports (:mod:`skillprior.reports`) have their own packages.
"""

import importlib

_EXPORTS = {
    "run_curriculum": "curriculum",
    "run_execution": "execution",
    "run_feature_selection": "feature_selection",
    "run_goal_prediction": "goal_prediction",
    "run_refinement": "refinement",
}


def __getattr__(name: str):
    """Lazy (so that choosing one experiment does not import the others' dependencies, and
    ``python -m skillprior.experiments.<module>`` imports cleanly)."""
    if name in _EXPORTS:
        module = importlib.import_module(f"skillprior.experiments.{_EXPORTS[name]}")
        return getattr(module, name)
    raise AttributeError(f"module 'skillprior.experiments' has no attribute {name!r}")


__all__ = list(_EXPORTS)

"""The experiments the Hydra app can run: ``experiment.name`` → a run function.

A run function takes the composed config (plain containers, ``app.job_config``) and the run
directory, and returns the experiment's JSON-ready result (``summary``, ``trials``, ...). The
registry lists where each one lives (imported when it runs, so that choosing one experiment does
not import the others' dependencies — execution's SAPIEN, for one). Add an experiment by adding
its ``"module:function"`` and a one-line description here.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from pathlib import Path
from types import MappingProxyType
from typing import NamedTuple

RunFunction = Callable[[dict, Path], dict]


class Entry(NamedTuple):
    """A registered experiment: where its run function lives, and what it does in one line."""

    target: str       # "module:function"
    description: str  # shown by the experiment app's --help


REGISTRY: Mapping[str, Entry] = MappingProxyType({
    "feature_selection": Entry(
        "skillprior.experiments.registry:run_feature_selection_config",
        "Sec. V-B, Figs. 8-10: meta vs uniform prior for SSVS feature selection"),
    "goal_prediction": Entry(
        "skillprior.experiments.registry:run_goal_prediction_config",
        "Sec. V-C, Fig. 11: goal RMSE of a held-out demo with each method's features"),
    "curriculum": Entry(
        "skillprior.experiments.registry:run_curriculum_config",
        "beyond the paper: skills learned one after another, each joining the meta prior"),
    "execution": Entry(
        "skillprior.experiments.execution:run_from_config",
        "Sec. V-D: the learned skills executed in new SAPIEN scenes (success rates)"),
    "refinement": Entry(
        "skillprior.experiments.refinement:run_from_config",
        "beyond the paper: skills refined by CMA-ES policy search, before / after"),
    "diagnose_meta": Entry(
        "skillprior.experiments.diagnose_meta:run_from_config",
        "why the meta prior over-selects: its trials against SSVS by feature group"),
})
EXPERIMENTS: tuple[str, ...] = tuple(REGISTRY)


def get_experiment(name: str) -> RunFunction:
    """The run function of experiment ``name``; ValueError for an unknown name."""
    try:
        target = REGISTRY[name].target
    except KeyError:
        raise ValueError(f"experiment.name: expected one of {EXPERIMENTS}, got {name!r}"
                         ) from None
    module, function = target.split(":")
    return getattr(importlib.import_module(module), function)


def help_lines() -> str:
    """One line per experiment, ``  <name>  <description>`` (the names aligned)."""
    width = max(map(len, REGISTRY))
    return "\n".join(f"  {name:<{width}}  {e.description}" for name, e in REGISTRY.items())


# -- the experiments on the task files' skills (no simulation) ---------------------------------


def _skills_and_common(config: dict) -> tuple[dict, dict]:
    from skillprior.experiments.config_files import check_task_skills, experiment_files
    from skillprior.learn.task_skills import load_skills

    exp = config["experiment"]
    files, tasks = experiment_files(config)
    skills = load_skills(files, parts=config.get("parts", "oracle"))
    check_task_skills(skills, config)
    targets = exp.get("skills") or [s for s, d in skills.items() if d.task in tasks]
    common = {"targets": targets, "repetitions": int(exp["repetitions"]),
              "seed": int(config["seed"]), "ssvs": config.get("ssvs"),
              "progress": bool(config.get("progress", False))}
    return skills, common


def _opt_float(exp: dict, key: str) -> float | None:
    """``exp[key]`` as a float, or None where it is absent or null; anything else raises a
    ValueError naming ``experiment.<key>``."""
    x = exp.get(key)
    if x is None:
        return None
    try:
        return float(x)
    except (TypeError, ValueError):
        raise ValueError(f"experiment.{key}: expected a number or null, got {x!r}") from None


def run_feature_selection_config(config: dict, run_dir: Path) -> dict:
    """:func:`skillprior.experiments.feature_selection.run_feature_selection` from a config."""
    from skillprior.experiments.feature_selection import run_feature_selection

    skills, common = _skills_and_common(config)
    exp = config["experiment"]
    return run_feature_selection(skills, priors=config.get("priors") or {},
                                 n_demos=int(exp["n_demos"]),
                                 zero_division=float(exp.get("zero_division", 0.0)), **common)


def run_goal_prediction_config(config: dict, run_dir: Path) -> dict:
    """:func:`skillprior.experiments.goal_prediction.run_goal_prediction` from a config."""
    from skillprior.experiments.goal_prediction import run_goal_prediction

    skills, common = _skills_and_common(config)
    exp = config["experiment"]
    return run_goal_prediction(skills, priors=config.get("priors") or {},
                               n_train=int(exp["n_train"]),
                               min_std=float(exp.get("min_feature_std", 0.0)),
                               rtol=_opt_float(exp, "pinv_rtol"),
                               unobserved=str(exp.get("unobserved_features", "as_filled")),
                               clip_range=_opt_float(exp, "clip_features"),
                               **common)


def run_curriculum_config(config: dict, run_dir: Path) -> dict:
    """:func:`skillprior.experiments.curriculum.run_curriculum` from a config (the meta prior's
    settings from ``priors.meta``)."""
    from skillprior.experiments.curriculum import run_curriculum

    skills, common = _skills_and_common(config)
    exp = config["experiment"]
    meta = dict((config.get("priors") or {}).get("meta") or {})
    meta.pop("kind", None)
    return run_curriculum(skills, order=exp.get("order"), shuffle=bool(exp.get("shuffle", True)),
                          labels=exp.get("labels", "selected"),
                          n_teacher=int(exp.get("n_teacher", 1)), n_demos=int(exp["n_demos"]),
                          initial_c=float(exp.get("initial_c", 0.0997)), meta=meta, **common)

"""The experiment registry and the import structure (data flows forward: sim never imports
experiments; the app reaches the experiments through the registry only)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from skillprior.experiments.registry import EXPERIMENTS, REGISTRY, get_experiment


def test_every_registered_experiment_resolves_to_a_function():
    assert {"feature_selection", "goal_prediction", "curriculum", "execution"} <= set(EXPERIMENTS)
    for name in EXPERIMENTS:
        assert callable(get_experiment(name)), REGISTRY[name]


def test_an_unknown_experiment_is_named():
    with pytest.raises(ValueError, match=r"experiment.name: expected one of .*'nope'"):
        get_experiment("nope")


def _modules_after(statement: str) -> list[str]:
    code = (f"{statement}\nimport sys\n"
            "print('\\n'.join(m for m in sys.modules if m.startswith('skillprior')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True)
    return out.stdout.split()


def test_sim_does_not_import_experiments():
    mods = _modules_after("import skillprior.sim.executor, skillprior.sim.collisions, "
                          "skillprior.skill_plan")
    assert "skillprior.sim.executor" in mods
    assert not [m for m in mods if m.startswith("skillprior.experiments")]


def test_perception_does_not_import_experiments():
    """The part pool reads the job's cores from skillprior.cores, not the experiments."""
    mods = _modules_after("from skillprior.perception.task_parts import part_workers\n"
                          "assert part_workers() >= 1")
    assert "skillprior.perception.task_parts" in mods and "skillprior.cores" in mods
    assert not [m for m in mods if m.startswith("skillprior.experiments")]


def test_the_app_does_not_import_the_experiments_until_one_runs():
    mods = _modules_after("import skillprior.experiments.app")
    assert "skillprior.experiments.registry" in mods
    assert "skillprior.experiments.execution" not in mods
    assert "skillprior.sim.executor" not in mods


def test_goal_prediction_numbers_name_the_bad_key():
    """A config number that is not one names its key (``experiment.clip_features``)."""
    from skillprior.experiments.registry import _opt_float

    assert _opt_float({}, "clip_features") is None
    assert _opt_float({"clip_features": None}, "clip_features") is None
    assert _opt_float({"clip_features": "0.5"}, "clip_features") == 0.5
    with pytest.raises(ValueError, match=r"experiment\.clip_features: expected a number"):
        _opt_float({"clip_features": "abc"}, "clip_features")

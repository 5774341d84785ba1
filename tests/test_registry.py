"""The experiment registry and the import structure (data flows forward: sim never imports
experiments; the app reaches the experiments through the registry only)."""

from __future__ import annotations

import json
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


FRESH_IMPORTS = {
    "sim": ("import skillprior.sim.execute.executor, skillprior.sim.execute.collisions, "
            "skillprior.skill.plan"),
    "perception": "from skillprior.perception.task_parts import part_workers\n"
                  "assert part_workers() >= 1",
    "app": "import skillprior.experiments.runner",
}

_REPORT = """
import json, sys
out = {}
for name, statement in json.loads(sys.argv[1]).items():
    for m in [m for m in sys.modules if m.startswith("skillprior")]:
        del sys.modules[m]
    try:
        exec(statement, {})
        out[name] = [m for m in sys.modules if m.startswith("skillprior")]
    except Exception as e:
        out[name] = f"{type(e).__name__}: {e}"
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def fresh_imports() -> dict:
    """The skillprior modules each statement of FRESH_IMPORTS imports, all measured in ONE new
    interpreter: before each statement skillprior's modules are dropped from sys.modules, so it
    imports the skillprior modules a fresh interpreter would (the third-party modules an earlier
    statement loaded stay; they import nothing of skillprior: one interpreter per statement gave
    the same lists)."""
    proc = subprocess.run([sys.executable, "-c", _REPORT, json.dumps(FRESH_IMPORTS)],
                          capture_output=True, text=True, timeout=300, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _modules_after(fresh_imports: dict, name: str) -> list[str]:
    mods = fresh_imports[name]
    assert isinstance(mods, list), f"{FRESH_IMPORTS[name]!r} failed: {mods}"
    return mods


def test_sim_does_not_import_experiments(fresh_imports):
    mods = _modules_after(fresh_imports, "sim")
    assert "skillprior.sim.execute.executor" in mods
    assert not [m for m in mods if m.startswith("skillprior.experiments")]


def test_perception_does_not_import_experiments(fresh_imports):
    """The part pool reads the job's cores from skillprior.cores, not the experiments."""
    mods = _modules_after(fresh_imports, "perception")
    assert "skillprior.perception.task_parts" in mods and "skillprior.cores" in mods
    assert not [m for m in mods if m.startswith("skillprior.experiments")]


def test_the_app_does_not_import_the_experiments_until_one_runs(fresh_imports):
    mods = _modules_after(fresh_imports, "app")
    assert "skillprior.experiments.registry" in mods
    assert "skillprior.experiments.execution" not in mods
    assert "skillprior.sim.execute.executor" not in mods


def test_goal_prediction_numbers_name_the_bad_key():
    """A config number that is not one names its key (``experiment.clip_features``)."""
    from skillprior.experiments.registry import _opt_float

    assert _opt_float({}, "clip_features") is None
    assert _opt_float({"clip_features": None}, "clip_features") is None
    assert _opt_float({"clip_features": "0.5"}, "clip_features") == 0.5
    with pytest.raises(ValueError, match=r"experiment\.clip_features: expected a number"):
        _opt_float({"clip_features": "abc"}, "clip_features")

"""The sabotaged control's direction sweep (skillprior.skill.plan.sabotage_directions,
skillprior.experiments.sabotage, experiment.sabotage_directions of the execution experiment).

The run test executes the rules of two rendered place demos (conftest's ``rendered_task``)
kinematically (``physics=False``, mesh clouds, one execution, no pictures).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from skillprior.experiments.sabotage import TABLE_FILE, sweep_controls, sweep_summary, sweep_table
from skillprior.sim.execute.controls import rule_skill
from skillprior.sim.execute.executor import ExecutionConfig
from skillprior.skill.plan import (
    DIRECTIONS,
    SABOTAGE_OFFSET,
    SkillPlan,
    displace_goal,
    sabotage_directions,
)

KINEMATIC = ExecutionConfig(executions=1, clouds="mesh", png=False, physics=False)


def test_the_six_directions_are_the_task_frames_axes_at_5_cm():
    offsets = sabotage_directions()
    assert tuple(offsets) == DIRECTIONS == ("+x", "-x", "+y", "-y", "+z", "-z")
    vectors = np.array(list(offsets.values()))
    # each row is 5 cm along one axis: the rows are ±0.05 × the identity's rows
    np.testing.assert_array_equal(vectors, 0.05 * np.array(
        [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]))
    assert offsets["+x"] == SABOTAGE_OFFSET
    assert sabotage_directions(0.02)["-y"] == (0.0, -0.02, 0.0)
    for bad in (0.0, -0.05, float("nan")):
        with pytest.raises(ValueError, match="sabotage distance"):
            sabotage_directions(bad)


def test_displaced_goals_of_the_rule_are_the_six_offsets():
    """Each direction's plan differs from the rule only in the goal offset's constant, by
    exactly that direction's displacement."""
    from skillprior.sim.tasks import get_task

    task = get_task("push")
    rule = SkillPlan(rule_skill(task, "push"), 2.0)
    for d, off in sabotage_directions().items():
        moved = displace_goal(rule, off)
        delta = (moved.skill.bias - rule.skill.bias).numpy()
        np.testing.assert_allclose(delta[:, 0], off, atol=1e-15, err_msg=d)
        assert not delta[:, 1:].any() and (moved.skill.weights == rule.skill.weights).all()
        assert moved.skill.metadata["goal_displacement"] == list(off)


def test_sweep_controls_reuse_the_headline_control_only_where_it_is_the_same():
    execute, executed_as = sweep_controls(["ground_truth", "sabotaged"], SABOTAGE_OFFSET)
    assert executed_as == {"+x": "sabotaged", **{d: f"sabotaged{d}" for d in DIRECTIONS[1:]}}
    assert set(execute) == {f"sabotaged{d}" for d in DIRECTIONS[1:]}
    # no headline control, or another headline offset: all six are executed
    assert len(sweep_controls(["ground_truth"], SABOTAGE_OFFSET)[0]) == 6
    assert len(sweep_controls(["sabotaged"], (0.0, 0.05, 0.0))[1]) == 6
    assert sweep_controls(["sabotaged"], (0.0, 0.05, 0.0))[1]["+y"] == "sabotaged"


def _row(prior, skill, success, failure=None):
    return {"prior": prior, "skill": skill, "success": float(success),
            "reason": "ok" if success else failure.split(":")[0], "failure": failure}


def test_sweep_summary_counts_failures_and_reasons_per_direction_and_skill():
    trials = [_row("sabotaged", "pour", True), _row("sabotaged", "pour", True),
              _row("sabotaged-y", "pour", False, "check: share_in_bowl"),
              _row("sabotaged-y", "pour", True),
              _row("sabotaged-y", "place", False, "collision: arm-table"),
              _row("meta", "pour", False, "check: share_in_bowl"),  # not the sweep's
              _row("ground_truth", "pour", True)]
    out = sweep_summary(trials, ["place", "pour"], {"+x": "sabotaged", "-y": "sabotaged-y"})
    assert list(out) == ["+x", "-y"]
    assert out["+x"]["n"] == 2 and out["+x"]["failed"] == 0 and out["+x"]["fails"] == 0.0
    assert out["+x"]["offset_m"] == [0.05, 0.0, 0.0] and out["+x"]["executed_as"] == "sabotaged"
    assert out["+x"]["per_skill"]["place"] == {"n": 0, "failed": 0, "fails": None,
                                               "reasons": {}}
    minus_y = out["-y"]
    assert (minus_y["n"], minus_y["failed"]) == (3, 2) and minus_y["fails"] == pytest.approx(2 / 3)
    assert minus_y["per_skill"]["pour"] == {"n": 2, "failed": 1, "fails": 0.5,
                                            "reasons": {"check: share_in_bowl": 1}}
    assert minus_y["reasons"] == {"check: share_in_bowl": 1, "collision: arm-table": 1}
    table = sweep_table(out, ["place", "pour"],
                        [r for r in trials if r["prior"] == "ground_truth"])
    assert "| skill | ground_truth | +x | -y |" in table
    assert "| pour | 0/1 | 0/2 | 1/2 |" in table and "| place | — | — | 1/1 |" in table
    assert "| **overall** | 0/1 | 0/2 (0.0 %) | 2/3 (66.7 %) |" in table
    assert "| pour | — | check: share_in_bowl 1 |" in table
    with pytest.raises(ValueError, match="no offset"):
        sweep_summary(trials, ["pour"], {"+w": "sabotaged+w"})


def test_the_sweep_option_reports_every_direction_on_a_tiny_kinematic_run(rendered_task,
                                                                          tmp_path):
    from skillprior.experiments.execution import run_execution

    place_file = rendered_task("place", seed=0, n_per_set=1, object_sets=[0, 1])
    res = run_execution({"place": place_file}, None, {"meta": "ground_truth"}, tmp_path / "on",
                        config=KINEMATIC, sabotage_directions=True)
    summary = res["summary"]
    sweep = summary["sabotage_directions"]
    assert list(sweep) == list(DIRECTIONS)
    for entry in sweep.values():
        assert set(entry) == {"offset_m", "executed_as", "n", "failed", "fails", "reasons",
                              "per_skill"}
        assert set(entry["per_skill"]) == {"place"} and entry["n"] == 1
        assert entry["fails"] == 1.0 - next(t["success"] for t in res["trials"]
                                            if t["prior"] == entry["executed_as"])
        assert sum(entry["per_skill"]["place"]["reasons"].values()) == entry["failed"]
    # +x is the headline control's trial; the other five ran as their own controls
    assert sweep["+x"]["executed_as"] == "sabotaged"
    assert sweep["+x"]["fails"] == 1.0 - summary["sabotaged"]["success"]["overall"]
    rows = {t["prior"]: t for t in res["trials"]}
    assert set(rows) == {"meta", "ground_truth", "sabotaged",
                         *(f"sabotaged{d}" for d in DIRECTIONS[1:])}
    assert all(rows[n]["control"] for n in rows if n != "meta") and not rows["meta"]["control"]
    assert len({rows[n]["seed"] for n in rows}) == 1  # one scene for all (paired)
    for d, off in sabotage_directions().items():  # each run's goal error is its displacement
        np.testing.assert_allclose(rows[sweep[d]["executed_as"]]["goal_error_cm"],
                                   100 * np.array(off), atol=1e-3, err_msg=d)
    table = (tmp_path / "on" / TABLE_FILE).read_text()
    assert TABLE_FILE in res["artefacts"]
    assert "| skill | ground_truth | +x | -x | +y | -y | +z | -z |" in table
    cells = [f"{sweep[d]['per_skill']['place']['failed']}/1" for d in DIRECTIONS]
    gt = f"{int(1 - rows['ground_truth']['success'])}/1"
    assert f"| place | {gt} | " + " | ".join(cells) + " |" in table
    assert res["settings"]["sabotage_directions"] is True
    # off (the default): the headline result is unchanged, without the sweep
    off = run_execution({"place": place_file}, None, {"meta": "ground_truth"},
                        tmp_path / "off", config=replace(KINEMATIC))
    assert "sabotage_directions" not in off["summary"]
    assert not (tmp_path / "off" / TABLE_FILE).exists()
    for name in ("meta", "ground_truth", "sabotaged"):
        assert off["summary"][name]["success"] == summary[name]["success"]
    assert [t["prior"] for t in off["trials"]] == ["meta", "ground_truth", "sabotaged"]


def test_the_config_flag_must_be_a_bool(tmp_path):
    from skillprior.experiments.execution import run_from_config

    config = {"experiment": {"sabotage_directions": "all"}, "data_dir": str(tmp_path),
              "seed": 0, "task": {"tasks": ["place"]}}
    with pytest.raises(ValueError, match="sabotage_directions: expected true or false"):
        run_from_config(config, tmp_path / "run")

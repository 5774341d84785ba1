"""Skills executed in PhysX and judged on simulated states (skillprior.sim.execute.physx_world and
the
executor's physics mode): contact failures on hand-built runs, and a real place execution
whose rule skill succeeds and whose goal displaced by 5 cm fails."""

from __future__ import annotations

import numpy as np
import pytest

from skillprior.sim.execute.physx_world import PhysicalRun, contact_failures, strip_rows

TABLE_Z = 0.65


def _run(touching, z_end=None, n=None):
    n = n or len(touching)
    P = np.tile(np.eye(4), (n, 1, 1))
    P[:, 2, 3] = TABLE_Z
    poses = {"o1": P.copy(), "o2": P.copy(), "o3": P.copy()}
    if z_end is not None:
        poses["o3"][-1, 2, 3] = z_end
    return PhysicalRun(np.zeros((n, 8)), np.tile(np.eye(4), (n, 1, 1)), poses,
                       [frozenset(t) for t in touching], [np.zeros((0, 3))] * n,
                       np.arange(n) * 0.01, 5 * (n - 1))


ALLOWED = [("o1", "o2")]


@pytest.mark.parametrize("touching, expected", [
    ([set(), {("object-table", "o2", "table")}], []),  # resting objects are fine
    ([{("robot-table", "r_forearm_link", "table")}], ["arm-table:r_forearm_link"]),
    ([{("robot-object", "r_gripper_l_finger_link", "o2")}], []),  # o2 is the skill's target
    ([{("robot-object", "r_gripper_l_finger_link", "o3")}], ["arm-o3:r_gripper_l_finger_link"]),
    ([{("object-object", "o1", "o2")}], []),  # the task allows it
    ([set(), {("object-object", "o1", "o3")}], ["o1-o3"]),
    ([{("object-ground", "o3", "ground")}], ["knocked_off:o3"]),
])
def test_contact_failures(touching, expected):
    assert contact_failures(_run(touching), ALLOWED, TABLE_Z) == expected


def test_object_ending_below_the_table_is_knocked_off():
    assert contact_failures(_run([set(), set()], z_end=TABLE_Z - 0.3), ALLOWED, TABLE_Z) == [
        "knocked_off:o3"]
    assert contact_failures(_run([set(), set()], z_end=TABLE_Z - 0.001), ALLOWED, TABLE_Z) == []


def test_strip_rows_pick_the_first_allowed_contact():
    rows = [set(), {("object-table", "o1", "table")}, {("object-object", "o1", "o2")}, set()]
    assert strip_rows(_run(rows), ALLOWED) == {"first": 0, "contact": 2, "last": 3}
    assert strip_rows(_run([*rows[:2], set(), set()]), ALLOWED)["contact"] == 1
    assert strip_rows(_run([set()] * 5), ALLOWED)["contact"] == 2


@pytest.mark.parametrize("plan, succeeds", [("rule", True), ("displaced", False)])
def test_place_rule_rests_on_can_displaced_goal_does_not(place_physx, plan, succeeds):
    """The rule's place and the same with the goal 5 cm along x (the cup's centre off the can's
    top), executed in PhysX (conftest's place_physx, which test_execution.py reads too)."""
    outcome, physics_steps, png = place_physx[plan]
    assert outcome.success == succeeds, (outcome.reason, outcome.details, outcome.detail)
    assert outcome.details["rests_on_target"] == float(succeeds)
    assert physics_steps == outcome.physics_steps > 0
    kinds = {e["kind"] for e in outcome.contacts}
    assert "object-table" in kinds  # the objects rest on the table throughout
    if succeeds:  # the cup rests on the can
        assert any({e["a"], e["b"]} == {"o1", "o2"} for e in outcome.contacts)
    assert png.is_file() and png.stat().st_size > 10_000


DURATIONS = {"tilt": 3.2, "cut_prep": 2.7, "cut": 2.2, "wipe_prep": 2.9, "wipe": 3.5,
             "push_prep": 2.6, "push": 2.2}
"""s: the skills' durations (the demos' means in the main job's task files, rounded)."""
SABOTAGE_TERMS = {"tilt": {"edge_slide"}, "cut_prep": {"over_cut_region"},
                  "cut": {"draw_back"}, "wipe_prep": {"near_edge_inside"},
                  "wipe": {"far_edge_at_end"}, "push_prep": None, "push": {"push_distance"}}
"""The check's term that a goal 5 cm further along x breaks (the task docstrings' reasons; None:
any failure, push_prep's tool runs into the block)."""


@pytest.fixture(scope="module", params=["tilt", "cut", "wipe", "push"])
def control_runs(request):
    """One new scene of the task in PhysX, executed by the rules and by the rules with the goal
    displaced by 5 cm along x (the sabotaged control); orientation from the task's schedule."""
    from skillprior.experiments.execution import execution_seed
    from skillprior.sim.execute.controls import rule_skill
    from skillprior.sim.execute.executor import ExecutionConfig, Executor
    from skillprior.skill.plan import SkillPlan, displace_goal

    name = request.param
    ex = Executor(name, ExecutionConfig(clouds="mesh", png=False, physics=True,
                                        orientation="task"))
    scene = ex.prepare(execution_seed(0, name, 0), 0)
    rule = {s: SkillPlan(rule_skill(ex.task, s), DURATIONS[s]) for s in ex.task.skills}
    sabotaged = {s: displace_goal(p) for s, p in rule.items()}
    return ex.execute(scene, rule).outcomes, ex.execute(scene, sabotaged).outcomes


def test_rules_succeed_and_the_goal_5cm_along_x_fails_the_new_terms(control_runs):
    """The rules pass every skill's check in PhysX; the sabotaged control fails every skill, and
    by the term the 5 cm breaks (a prep failure: the next skill starts from the teacher's)."""
    rule, sabotaged = control_runs
    for o in rule:
        assert o.success, (o.skill, o.reason, o.failed_terms, o.details, o.detail)
    for o in sabotaged:
        assert not o.success, (o.skill, o.details)
        terms = SABOTAGE_TERMS[o.skill]
        assert terms is None or (o.reason == "check" and terms <= set(o.failed_terms)), (
            o.skill, o.reason, o.failed_terms, o.details, o.detail)
    assert [o.started_from for o in sabotaged[1:]] == ["teacher"] * (len(sabotaged) - 1)


def test_an_execution_does_not_depend_on_the_strips_drawn_before_it(tmp_path):
    """Each execution starts from the same physical state: drawing a strip re-poses the robot
    kinematically (which also sets every joint drive's target to the pose drawn), and the next
    execution's reset puts the joints it does not drive back where the scene was built
    (issue 10: after a strip the fingers started 1e-5 to 1e-4 rad off, and the ground-truth
    wipe followed the same joint path up to 0.2 rad apart and failed). The same scene and
    plans give the same PhysX rows bit for bit, before and after a strip."""
    from skillprior.experiments.execution import execution_seed
    from skillprior.sim.execute.controls import rule_skill
    from skillprior.sim.execute.executor import ExecutionConfig, Executor
    from skillprior.sim.execute.physx_arm import ARM_JOINTS
    from skillprior.skill.plan import SkillPlan

    ex = Executor("wipe", ExecutionConfig(clouds="mesh", png=False, physics=True,
                                          orientation="task"))
    scene = ex.prepare(execution_seed(0, "wipe", 2), 2)
    rule = {s: SkillPlan(rule_skill(ex.task, s), DURATIONS[s]) for s in ex.task.skills}
    first = ex.execute(scene, rule)
    for k in range(len(first.runs)):
        assert ex.save_strip(first, k, tmp_path / f"strip{k}.png").is_file()
    robot = ex.world(scene.objects).scene.robot
    drawn = {j.name: float(j.drive_target[0]) for j in robot.get_active_joints()}
    second = ex.execute(scene, rule)
    for a, b in zip(first.runs, second.runs, strict=True):
        assert np.array_equal(a.physical.q, b.physical.q), (
            a.skill, float(np.abs(a.physical.q - b.physical.q).max()))
        assert all(np.array_equal(a.physical.poses[s], b.physical.poses[s])
                   for s in a.physical.poses), a.skill
    initial = ex.world(scene.objects).scene.initial_joints
    moved = [n for n, v in drawn.items() if n not in ARM_JOINTS and v != initial[n]]
    assert moved, "the strip left the undriven joints' targets where the scene was built"

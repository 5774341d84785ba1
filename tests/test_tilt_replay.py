"""Tilt's kinematic replay: the table holds the box up (skillprior.sim.tasks.tilt).

The rules' ground truth moves the hand on a straight DMP path while the box turns, so the box,
rigid in the hand, would swing its edge into the table; in PhysX the table pushes it back. The
replay (:meth:`TiltTask.replay_objects`) lifts it out; the demonstrator's motion is unchanged.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from skillprior.experiments.execution import execution_seed
from skillprior.geometry import pose, rot
from skillprior.sim.execute.controls import rule_skill
from skillprior.sim.execute.executor import ExecutionConfig, Executor
from skillprior.sim.tasks import get_task
from skillprior.sim.tasks.object_geometry import Geometry
from skillprior.sim.tasks.rollouts import SkillContext
from skillprior.sim.tasks.tilt import rest_on_table
from skillprior.skill.plan import SkillPlan

TABLE_Z = 0.7


@pytest.fixture(scope="module")
def box() -> Geometry:
    ex = Executor("tilt", ExecutionConfig(clouds="mesh", png=False, physics=False))
    scene = ex.prepare(execution_seed(0, "tilt", 0), 0)
    return ex.teacher(scene.objects).geometry["o1"]


def _lowest(g: Geometry, T: np.ndarray) -> float:
    """The lowest mesh vertex (not the hull rest_on_table uses) at pose T."""
    return float((g.vertices @ T[:3, :3].T + T[:3, 3])[:, 2].min())


def test_rest_on_table_lifts_only_poses_below_the_table(box):
    sunk = pose(rot("x", math.radians(40.0)), (0.7, 0.0, TABLE_Z - 0.01))
    above = pose(rot("x", math.radians(10.0)), (0.7, 0.0, TABLE_Z + 0.2))
    T = np.stack([sunk, above])
    out = rest_on_table(T, box, TABLE_Z)
    assert _lowest(box, sunk) < TABLE_Z - 0.01  # the case is real: the box is in the table
    assert _lowest(box, out[0]) == pytest.approx(TABLE_Z, abs=1e-12)
    np.testing.assert_array_equal(out[0, :3, :3], sunk[:3, :3])  # lifted, not turned
    np.testing.assert_array_equal(out[0, :2, 3], sunk[:2, 3])
    np.testing.assert_array_equal(out[1], above)
    np.testing.assert_array_equal(T[0], sunk)  # the input is not changed


def test_rest_on_table_refuses_a_single_pose(box):
    with pytest.raises(ValueError, match=r"\(N, 4, 4\).*\(4, 4\)"):
        rest_on_table(np.eye(4), box, TABLE_Z)


def test_ground_truth_tilt_replays_without_sinking_into_the_table():
    ex = Executor("tilt", ExecutionConfig(clouds="mesh", png=False, physics=False,
                                          orientation="task"))
    scene = ex.prepare(execution_seed(0, "tilt", 0), 0)
    teacher = scene.reference["tilt"]
    plan = SkillPlan(rule_skill(ex.task, "tilt"), (len(teacher.hand) - 1) / ex.config.rate_hz)
    result = ex.execute(scene, {"tilt": plan})
    (out,) = result.outcomes
    (run,) = result.runs
    g, task = ex.teacher(scene.objects).geometry["o1"], ex.task
    rigid = run.hand @ scene.grasp  # the box rigid in the hand, as the demonstrator moves it
    sink = task.table_z - min(_lowest(g, T) for T in rigid)
    assert sink > ex.config.table_tol  # what the replay failed on before: the box in the table
    assert out.success and out.reason == "ok" and "table" not in out.hits, out
    assert out.details["below_table"] < 1e-12
    assert min(_lowest(g, T) for T in run.poses["o1"]) >= task.table_z - 1e-9
    # lifted only: the box turns with the hand, its x-y follows the hand
    np.testing.assert_allclose(run.poses["o1"][:, :3, :3], rigid[:, :3, :3], atol=1e-12)
    np.testing.assert_allclose(run.poses["o1"][:, :2, 3], rigid[:, :2, 3], atol=1e-12)


def test_the_demonstrator_keeps_the_rigid_box_and_the_replay_lifts_it(box):
    task = get_task("tilt")
    grasp = np.linalg.inv(pose(rot("z", -0.5), (0.0, 0.06, 0.1)))
    start = pose(rot("z", -0.5), (0.7, 0.06, task.table_z + 0.1))
    # the hand turns the box about x and dips 3 cm: the rigid box goes into the table
    hand = np.stack([pose(rot("x", a) @ start[:3, :3], start[:3, 3] - (0, 0, 0.03 * a))
                     for a in np.linspace(0.0, math.pi / 2, 7)])
    ctx = SkillContext("tilt", None, start, {"o1": start @ grasp, "o2": np.eye(4),
                                             "o3": np.eye(4)}, grasp, {"o1": box},
                       task.table_z)
    rigid = task.move_objects(ctx, hand)
    np.testing.assert_array_equal(rigid["o1"], hand @ grasp)
    assert min(_lowest(box, T) for T in rigid["o1"]) < task.table_z - 0.01
    replay = task.replay_objects(ctx, hand)
    np.testing.assert_array_equal(replay["o1"], rest_on_table(hand @ grasp, box, task.table_z))
    for slot in ("o2", "o3"):
        np.testing.assert_array_equal(replay[slot], rigid[slot])

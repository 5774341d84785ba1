"""The PhysX runner on small real scenes: each check comes in a pair whose other half must fail.

Every test drives the PR2's right arm through PhysX (500 Hz physics, 100 Hz control) along a
joint path from IK, with catalogue objects as dynamic rigid bodies.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import trimesh

from skillprior.geometry import quat_wxyz
from skillprior.sim.execute.physx_arm import (
    ARM_JOINTS,
    PhysicsConfig,
    PhysicsRunner,
    count_spheres,
    in_cylinder,
    revolved_shell,
)
from skillprior.sim.world.objects import make_object
from skillprior.sim.world.scene import DEFAULT_JOINTS, SceneObject, TableScene, place_on_table

TABLE_Z = 0.65


@pytest.fixture(scope="module")
def kin():
    from skillprior.sim.teach.demonstrator import arm_kinematics

    return arm_kinematics("right", 0.15)


def _start_q(kin, p, R):
    from skillprior.robot import solve_ik

    q_ready = kin.limits.clamp(torch.tensor([DEFAULT_JOINTS[j] for j in kin.joint_names],
                                            dtype=kin.dtype))
    res = solve_ik(kin, torch.as_tensor(np.asarray(p, float)[None]),
                   torch.as_tensor(quat_wxyz(R[None])), q_init=q_ready, position_tol=1e-3,
                   orientation_tol=1e-2, restarts=8, generator=torch.Generator().manual_seed(0))
    assert res.all_success
    return res.q[0].numpy()


def _line(kin, q0, p0, p1, R, seconds, rate=30.0):
    """(times, q) of a min-jerk straight tool path from p0 to p1 at orientation R, by IK."""
    from skillprior.robot import track_ik

    n = max(2, round(seconds * rate) + 1)
    s = np.linspace(0, 1, n)
    s = s**3 * (10 - 15 * s + 6 * s**2)
    P = np.asarray(p0, float) + s[:, None] * (np.asarray(p1, float) - np.asarray(p0, float))
    res = track_ik(kin, torch.as_tensor(P), torch.as_tensor(quat_wxyz(np.repeat(R[None], n, 0))),
                   q_start=torch.as_tensor(q0), position_tol=1e-3, orientation_tol=1e-2,
                   restarts=0)
    assert res.all_success
    return np.linspace(0, seconds, n), res.q.numpy()


def _held(run: PhysicsRunner, name: str, grasp: np.ndarray) -> None:
    """Put ``name`` at ``tool @ grasp`` and hold it there."""
    run.scene.set_object_pose(name, run.tool_pose() @ grasp)
    run.grasp(name)


def _cup_and(name: str, other, pose: np.ndarray):
    """A handle-less cup (to be held) and catalogue object ``other``, named ``name``, at ``pose``
    (4, 4) in a dynamic scene: (cup, scene, runner, grasp), grasp (4, 4) the cup in the tool
    frame, held at half its height."""
    cup = make_object("cup", handle=False)
    scene = TableScene([SceneObject("cup", cup.mesh, np.eye(4), collision=cup.collision,
                                    mass=cup.mass),
                        SceneObject(name, other.mesh, pose, collision=other.collision,
                                    mass=other.mass)], dynamic=True)
    grasp = np.eye(4)
    grasp[2, 3] = -0.5 * cup.extents[2]
    return cup, scene, PhysicsRunner(scene), grasp


# -- push: a block the tool hits moves, one it misses does not ---------------------------------


@pytest.mark.parametrize("lateral, moves", [(0.0, True), (0.12, False)])
def test_pushed_block_moves_missed_block_stays(kin, lateral, moves):
    stick = trimesh.creation.box((0.16, 0.02, 0.02))  # a tool held along the hand's x axis
    block = make_object("wooden_block", length=0.08, width=0.06, height=0.10)
    scene = TableScene([SceneObject("stick", stick, np.eye(4), mass=0.1),
                        SceneObject("block", block.mesh, place_on_table(block.mesh, 0.78,
                                                                       -0.2 + lateral),
                                    collision=block.collision, mass=block.mass)], dynamic=True)
    run = PhysicsRunner(scene)
    R = np.eye(3)
    p0, p1 = np.array([0.52, -0.2, TABLE_Z + 0.07]), np.array([0.66, -0.2, TABLE_Z + 0.07])
    q0 = _start_q(kin, p0, R)
    run.reset(q0)
    _held(run, "stick", np.array([[1, 0, 0, 0.08], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]))
    start = scene.object_pose("block")[:3, 3]
    run.follow(*_line(kin, q0, p0, p1, R, 1.5), label="push")
    run.settle(1.0)
    moved = scene.object_pose("block")[:3, 3] - start
    touched = run.contacts.between("stick", "block") is not None
    if moves:
        assert moved[0] > 0.03, moved  # tip reaches 5 cm past the block's near face
        assert abs(moved[2]) < 0.005 and touched
    else:
        assert np.linalg.norm(moved) < 1e-3 and not touched, moved
    assert run.trace.physics_steps == 5 * (len(run.trace) - 1)
    assert not run.contacts.of_kind("robot-table", "robot-object")


# -- place: a cup released over the can's top rests on it; one released off it falls -----------


@pytest.mark.parametrize("offset, on_can", [(0.0, True), (0.07, False)])
def test_released_cup_settles_on_can(kin, offset, on_can):
    can = make_object("large_can")
    T_can = place_on_table(can.mesh, 0.72, -0.15)
    top = T_can[2, 3] + can.extents[2]
    cup, scene, run, grasp = _cup_and("can", can, T_can)
    R = np.eye(3)
    hang = -grasp[2, 3]  # the cup held at half its height
    p0 = np.array([0.60, -0.15 + offset, top + hang + 0.08])
    p1 = np.array([0.72, -0.15 + offset, top + hang + 0.003])
    q0 = _start_q(kin, p0, R)
    run.reset(q0)
    _held(run, "cup", grasp)
    run.follow(*_line(kin, q0, p0, p1, R, 2.0), label="place")
    carried = np.linalg.inv(run.tool_pose()) @ scene.object_pose("cup")
    assert np.allclose(carried[:3, 3], grasp[:3, 3], atol=2e-3)  # held without drift
    assert run.release() == "cup"
    run.settle(3.0)
    T = scene.object_pose("cup")
    upright = math.degrees(math.acos(np.clip(T[2, 2], -1, 1)))
    lowest = float((cup.mesh.vertices @ T[:3, :3].T + T[:3, 3])[:, 2].min())
    rests_on_can = abs(lowest - top) < 0.005 and upright < 5.0
    assert rests_on_can == on_can, (lowest - top, upright)
    if not on_can:
        assert run.contacts.between("cup", "table") is not None
    assert run.at_rest()


# -- pour: spheres tipped out of a held cup land in the bowl, or on the table beside it ---------


@pytest.mark.parametrize("bowl_y, in_bowl", [(-0.20, True), (0.12, False)])
def test_poured_spheres_land_in_bowl_or_on_table(kin, bowl_y, in_bowl):
    bowl = make_object("bowl")
    cup, scene, run, grasp = _cup_and("bowl", bowl, place_on_table(bowl.mesh, 0.72, bowl_y))
    R = np.eye(3)
    hang = -grasp[2, 3]
    p = np.array([0.72, -0.22, TABLE_Z + bowl.extents[2] + hang + 0.04])
    q0 = _start_q(kin, p, R)
    run.reset(q0)
    _held(run, "cup", grasp)
    T_cup = scene.object_pose("cup")
    run.spawn_spheres(8, (-0.02, -0.02, 0.006), (0.02, 0.02, 0.05), frame=T_cup)
    run.settle(0.5, label=None)  # the spheres come to rest in the cup
    held = in_cylinder(run.sphere_positions(), scene.object_pose("cup"), 0.5 * cup.extents[0],
                       0.0, cup.extents[2])
    assert held.all(), run.sphere_positions()  # the held cup holds them (they pass the fingers)
    roll = ARM_JOINTS.index("r_wrist_roll_joint")
    q1 = q0.copy()
    q1[roll] += math.radians(135)  # turn the cup about the hand's x axis: mouth down
    run.follow([0.0, 1.5], np.stack([q0, q1]), label="pour")
    run.settle(3.0)
    pts = run.sphere_positions()
    inside = in_cylinder(pts, scene.object_pose("bowl"), 0.5 * bowl.extents[0],
                         0.0, bowl.extents[2] + 0.01)
    where = count_spheres(pts, inside, TABLE_Z, run.config.sphere_radius)
    if in_bowl:
        assert where["inside"] == 8, where
    else:
        assert where["inside"] == 0 and where["on_table"] >= 1, where


# -- collisions: an arm driven into the table is a robot-table contact; one stopping above isn't


@pytest.mark.parametrize("depth, hits", [(-0.05, True), (0.05, False)])
def test_arm_driven_into_table_is_a_contact(kin, depth, hits):
    scene = TableScene([], dynamic=True)
    run = PhysicsRunner(scene)
    R = np.eye(3)
    p0, p1 = np.array([0.60, -0.2, TABLE_Z + 0.15]), np.array([0.60, -0.2, TABLE_Z + depth])
    q0 = _start_q(kin, p0, R)
    run.reset(q0)
    run.follow(*_line(kin, q0, p0, p1, R, 1.0), label="down")
    events = run.contacts.of_kind("robot-table")
    assert bool(events) == hits, [e.as_dict() for e in events]
    if hits:
        assert events[0].b == "table" and events[0].a.startswith("r_")
        assert events[0].max_impulse > run.config.contact_impulse
        assert run.tool_pose()[2, 3] > TABLE_Z + depth + 0.01  # the table stopped the hand


def test_tracking_and_rates(kin):
    """The arm follows a free-space path within 3 mm (DESIGN: 1.2 mm lag with feed-forward), and
    the trace's rows and steps follow the stated rates."""
    scene = TableScene([], dynamic=True)
    cfg = PhysicsConfig(physics_hz=500, control_hz=100)
    run = PhysicsRunner(scene, cfg)
    R = np.eye(3)
    p0, p1 = np.array([0.55, -0.25, 0.85]), np.array([0.70, -0.10, 0.95])
    q0 = _start_q(kin, p0, R)
    run.reset(q0)
    times, q = _line(kin, q0, p0, p1, R, 1.0)
    first, last = run.follow(times, q, label="move")
    assert (first, last) == (0, 100) and run.trace.physics_steps == 500
    arr = run.trace.arrays()
    lag = np.abs(arr["q"] - arr["q_target"]).max()
    fk = kin.matrix(torch.as_tensor(arr["q_target"])).numpy()[:, :3, 3]
    tool_err = np.linalg.norm(arr["tool"][:, :3, 3] - fk, axis=1).max()
    assert tool_err < 0.003, (tool_err, lag)
    assert np.linalg.norm(arr["tool"][-1, :3, 3] - p1) < 0.001  # measured 0.30 mm (2 runs)


def test_config_and_input_errors():
    with pytest.raises(ValueError, match="whole number"):
        PhysicsConfig(physics_hz=500, control_hz=300)
    scene = TableScene([], dynamic=False)
    with pytest.raises(ValueError, match="dynamic=True"):
        PhysicsRunner(scene)


def _in_hull(hull: trimesh.Trimesh, p: np.ndarray) -> bool:
    from scipy.spatial import ConvexHull

    eq = ConvexHull(hull.vertices).equations
    return bool(np.all(eq[:, :3] @ p + eq[:, 3] <= 1e-12))


def test_revolved_shell_is_hollow():
    bottle = make_object("bottle")
    shell = revolved_shell(bottle.mesh, thickness=0.003, sectors=12)
    centre = np.array([0.0, 0.0, 0.5 * bottle.extents[2]])
    assert not any(_in_hull(h, centre) for h in shell)  # the axis is free inside
    r, a = 0.5 * bottle.extents[0] - 0.0015, math.radians(15)  # inside a sector, not on a face
    wall = np.array([r * math.cos(a), r * math.sin(a), 0.05])
    assert any(_in_hull(h, wall) for h in shell)  # the wall is solid
    floor = np.array([0.0, 0.0, 0.0015])
    assert any(_in_hull(h, floor) for h in shell)  # so is the floor

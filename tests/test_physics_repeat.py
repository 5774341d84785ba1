"""A pour played twice from the same state gives the same particles, bit for bit.

The execution experiment plays every prior's and control's skills in one
:class:`~skillprior.sim.execute.physx_world.PhysicalWorld` per scene, one after another. A PhysX
scene that
has run carries state a pose reset does not clear (the spheres removed and re-added, contact
caches, the articulation's): in one world the same ground-truth pour put 23, 21 and 25 of 30
spheres in the bowl on three runs (seed 0, pour e1), so a pour's outcome depended on which
prior's pour ran before it. Each :meth:`PhysicalWorld.start` now plays in a fresh PhysX scene.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from skillprior.geometry import quat_wxyz
from skillprior.sim.execute.physx_arm import ARM_JOINTS
from skillprior.sim.world.scene import DEFAULT_JOINTS, place_on_table

TABLE_Z = 0.65


@pytest.fixture(scope="module")
def pour():
    """(world, q0, poses, q_path): the pour task's world (a bottle of 30 spheres, a bowl, a
    knife), the arm's start (8,), the objects' poses and a 1.5 s wrist roll of 135° (N, 8)."""
    from skillprior.robot import solve_ik
    from skillprior.sim.execute.physx_world import PhysicalWorld
    from skillprior.sim.tasks import get_task
    from skillprior.sim.teach.demonstrator import arm_kinematics
    from skillprior.sim.world.objects import make_object

    kin = arm_kinematics("right", 0.15)
    models = {"o1": make_object("bottle"), "o2": make_object("bowl"), "o3": make_object("knife")}
    world = PhysicalWorld(get_task("pour"), models, settle_s=1.0)
    bottle, bowl = models["o1"], models["o2"]
    hang = 0.5 * bottle.extents[2]  # held at half its height, upright
    p = np.array([0.70, -0.24, TABLE_Z + bowl.extents[2] + hang + 0.05])
    q_ready = kin.limits.clamp(torch.tensor([DEFAULT_JOINTS[j] for j in kin.joint_names],
                                            dtype=kin.dtype))
    res = solve_ik(kin, torch.as_tensor(p[None]), torch.as_tensor(quat_wxyz(np.eye(3)[None])),
                   q_init=q_ready, position_tol=1e-3, orientation_tol=1e-2, restarts=8,
                   generator=torch.Generator().manual_seed(0))
    assert res.all_success
    q0 = res.q[0].numpy()
    T_o1 = kin.matrix(torch.as_tensor(q0)).numpy()
    T_o1[2, 3] -= hang
    poses = {"o1": T_o1, "o2": place_on_table(bowl.mesh, 0.70, -0.10),
             "o3": place_on_table(models["o3"].mesh, 0.55, 0.25)}
    q1 = q0.copy()
    q1[ARM_JOINTS.index("r_wrist_roll_joint")] += math.radians(135)
    q_path = q0 + np.linspace(0, 1, 46)[:, None] * (q1 - q0)  # 1.5 s at 30 Hz
    return world, q0, poses, q_path


def _play(world, q0, poses, q_path) -> np.ndarray:
    """(30, 3) the spheres' centres after the pour and a settle."""
    world.start(q0, poses)
    world.simulate(q_path, 30.0)
    world.finish()
    return world.particles()


def test_the_same_pour_twice_in_one_world_ends_the_same(pour):
    world, q0, poses, q_path = pour
    first = _play(world, q0, poses, q_path)
    bottle = np.linalg.norm(first[:, :2] - poses["o1"][:2, 3], axis=1) < 0.05
    assert first.shape == (30, 3) and (~bottle).sum() >= 5  # the pour did pour
    second = _play(world, q0, poses, q_path)
    assert np.array_equal(first, second), np.abs(first - second).max()
    # a different pour in between (the wrist turned less) leaves the next one unchanged
    _play(world, q0, poses, q0 + 0.5 * (q_path - q0))
    third = _play(world, q0, poses, q_path)
    assert np.array_equal(first, third), np.abs(first - third).max()

"""The self filter from the URDF and joint states against the simulator's robot mask.

The reference is independent of the filter: the simulator renders the robot (SAPIEN, its ids);
the filter renders the URDF's meshes itself at the scene's joints (forward kinematics in
pytorch-kinematics, a numpy z-buffer) and compares depths."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from skillprior.perception.kinect import KinectNoise, apply_noise
from skillprior.perception.self_filter import (
    SelfFilter,
    SelfFilterConfig,
    render_depth,
    robot_pixels,
)


@pytest.fixture(scope="module")
def picture():
    from skillprior.sim.world.scene import READY_RIGHT_ARM, SceneObject, TableScene, place_on_table

    box = trimesh.creation.box((0.12, 0.08, 0.10))
    scene = TableScene([SceneObject("box", box, place_on_table(box, x=0.62, y=-0.12))],
                       joints=READY_RIGHT_ARM)
    frame = scene.render(color=False)
    return scene, frame


def _scores(mask, truth):
    both = (mask & truth).sum()
    return both / truth.sum(), both / mask.sum()


def test_robot_pixels_match_the_simulators_robot_mask(picture):
    scene, frame = picture
    truth = frame.mask(scene.robot_ids)
    assert truth.sum() > 5000  # the arm is in view
    sf = SelfFilter()
    mask = sf.mask(frame.depth, frame.valid, scene.joint_positions(), frame.T_base_camera,
                   frame.intrinsics)
    recall, precision = _scores(mask, truth)
    assert recall > 0.995 and precision > 0.97, (recall, precision)
    # the rendered depth is the simulator's where both see the robot
    depth = sf.render(scene.joint_positions(), frame.T_base_camera, frame.intrinsics,
                      *frame.depth.shape)
    assert np.median(np.abs(depth[truth] - frame.depth[truth])) < 1e-3
    # with the Kinect's noise
    noisy = apply_noise(frame, KinectNoise(), np.random.default_rng(0))
    mask = sf.mask(noisy.depth, noisy.valid, scene.joint_positions(), frame.T_base_camera,
                   frame.intrinsics)
    recall, precision = _scores(mask, noisy.mask(scene.robot_ids))
    assert recall > 0.99 and precision > 0.95, (recall, precision)
    # the box is not the robot
    assert mask[noisy.mask(scene.object_ids["box"])].mean() < 0.02


def test_other_joints_miss_the_robot(picture):
    """The filter follows the joints: the arm rendered elsewhere misses most of its pixels."""
    scene, frame = picture
    joints = {**scene.joint_positions(), "r_shoulder_pan_joint": -1.5}
    mask = SelfFilter().mask(frame.depth, frame.valid, joints, frame.T_base_camera,
                             frame.intrinsics)
    truth = frame.mask(scene.robot_ids)
    assert (mask & truth).sum() / truth.sum() < 0.7


def test_render_depth_of_a_square_facing_the_camera():
    K = np.array([[100.0, 0, 32], [0, 100.0, 24], [0, 0, 1]])
    z = 2.0
    square = np.array([[-0.2, -0.2, z], [0.2, -0.2, z], [0.2, 0.2, z], [-0.2, 0.2, z]])
    tri = square[[[0, 1, 2], [0, 2, 3]]]
    depth = render_depth(tri, np.eye(4), K, 48, 64)
    # the square spans u, v = 32 ± 10, 24 ± 10: 20 × 20 pixel centres
    assert np.isfinite(depth).sum() == 400
    assert np.allclose(depth[np.isfinite(depth)], z)
    assert np.isinf(depth[0, 0])
    with pytest.raises(ValueError, match="triangles"):
        render_depth(np.zeros((3, 3)), np.eye(4), K, 48, 64)


def test_robot_pixels_keep_what_lies_behind_or_before_the_robot():
    robot = np.full((5, 5), np.inf)
    robot[2, 2] = 1.0
    depth = np.array([[1.0, 1.01, 1.5, 0.5, 1.0]] * 5)
    mask = robot_pixels(depth, np.ones((5, 5), bool), robot, SelfFilterConfig(0.02, 1))
    assert not mask[:, 0].any() and not mask[:, 4].any()  # outside the dilation
    assert mask[1:4, 1].all() and not mask[1:4, 2].any() and not mask[1:4, 3].any()
    assert not mask[0].any() and not mask[4].any()
    with pytest.raises(ValueError, match="tolerance"):
        SelfFilterConfig(tolerance=0)

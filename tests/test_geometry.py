"""skillprior.geometry against independent references: scipy's rotations, trimesh's bounds."""

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from skillprior.geometry import (
    part_box,
    part_boxes,
    pose,
    poses_to_xyzwxyz,
    quat_to_matrix,
    quat_wxyz,
    transform_points,
    xyzwxyz_to_poses,
)

RNG = np.random.default_rng(0)
ROTATIONS = Rotation.random(50, random_state=1)


def test_quaternions_to_matrices_agree_with_scipy():
    xyzw = ROTATIONS.as_quat()
    wxyz = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    np.testing.assert_allclose(quat_to_matrix(wxyz), ROTATIONS.as_matrix(), atol=1e-14)
    # a non-unit quaternion is the same rotation once normalised; without, it is not one
    np.testing.assert_allclose(quat_to_matrix(3.0 * wxyz), ROTATIONS.as_matrix(), atol=1e-14)
    R = quat_to_matrix(3.0 * wxyz, normalise=False)
    assert not np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3))
    assert quat_to_matrix(wxyz.reshape(5, 10, 4)).shape == (5, 10, 3, 3)


def test_bad_quaternions_are_refused():
    with pytest.raises(ValueError, match="finite and non-zero"):
        quat_to_matrix(np.zeros(4))
    with pytest.raises(ValueError, match="finite and non-zero"):
        quat_to_matrix([np.nan, 0.0, 0.0, 1.0])


def test_matrices_to_quaternions_and_back():
    q = quat_wxyz(ROTATIONS.as_matrix())
    assert np.all(q[:, 0] >= 0) and np.allclose(np.linalg.norm(q, axis=1), 1.0)
    np.testing.assert_allclose(quat_to_matrix(q), ROTATIONS.as_matrix(), atol=1e-14)
    T = np.tile(np.eye(4), (50, 1, 1))
    T[:, :3, :3], T[:, :3, 3] = ROTATIONS.as_matrix(), RNG.normal(size=(50, 3))
    x = poses_to_xyzwxyz(T)
    assert x.shape == (50, 7)
    np.testing.assert_allclose(xyzwxyz_to_poses(x), T, atol=1e-14)


def test_points_are_moved_as_homogeneous_coordinates():
    T = pose(ROTATIONS[0].as_matrix(), (0.1, -0.2, 0.3))
    points = RNG.normal(size=(20, 3))
    homogeneous = np.c_[points, np.ones(20)] @ T.T
    np.testing.assert_allclose(transform_points(T, points), homogeneous[:, :3], atol=1e-15)


def test_part_boxes_are_the_axis_aligned_bounds():
    points = RNG.normal(size=(200, 3))
    labels = RNG.integers(0, 3, size=200)
    centre, extent = part_box(points)
    lo, hi = trimesh.PointCloud(points).bounds
    np.testing.assert_allclose(centre, (lo + hi) / 2)
    np.testing.assert_allclose(extent, hi - lo)
    centres, extents = part_boxes(points, labels, n_parts=4)
    for i in range(3):
        lo, hi = trimesh.PointCloud(points[labels == i]).bounds
        np.testing.assert_allclose(centres[i], (lo + hi) / 2)
        np.testing.assert_allclose(extents[i], hi - lo)
    assert np.isnan(centres[3]).all() and np.isnan(extents[3]).all()  # a part without points
    with pytest.raises(ValueError, match="200 points but 199 part labels"):
        part_boxes(points, labels[:-1])

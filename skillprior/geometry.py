"""Rotations, poses, point transforms and part boxes: the one definition of each.

Quaternions are ``(w, x, y, z)``; a pose vector is ``(x, y, z, qw, qx, qy, qz)`` (the data
files' layout), a pose matrix the (4, 4) homogeneous transform. A part's box is the axis-aligned
bounding box of its points: the paper's object features (Sec. III-B) are its centre minus the
hand's position (``pos``) and its extent (``len``) in the task frame.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation


def vec(*xs: float) -> np.ndarray:
    """A float64 vector of the given numbers."""
    return np.array(xs, dtype=np.float64)


def rot(axis: str, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` (rad) about the base axis ``"x"``, ``"y"`` or ``"z"``."""
    return Rotation.from_euler(axis, angle).as_matrix()


def pose(rotation: np.ndarray | None = None, translation: Sequence[float] = (0, 0, 0)
         ) -> np.ndarray:
    """(4, 4) homogeneous matrix."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def quat_to_matrix(q, normalise: bool = True) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from quaternions (..., 4) wxyz, in closed form.

    ``normalise``: divide by the norm first (False for quaternions already made unit, e.g. by a
    check that renormalised them). Raises ValueError for a non-finite or zero quaternion."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(q)) or np.any(n <= 1e-12):
        raise ValueError("quaternions must be finite and non-zero")
    w, x, y, z = np.moveaxis(q / n if normalise else q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) → unit wxyz quaternions (..., 4) with w ≥ 0."""
    q = Rotation.from_matrix(np.asarray(R).reshape(-1, 3, 3)).as_quat()  # xyzw
    q = np.concatenate([q[:, 3:], q[:, :3]], axis=1)
    q = np.where(q[:, :1] < 0, -q, q)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(*np.shape(R)[:-2], 4)


def poses_to_xyzwxyz(T: np.ndarray) -> np.ndarray:
    """Pose matrices (..., 4, 4) → pose vectors (..., 7) xyz + wxyz."""
    T = np.asarray(T, dtype=np.float64)
    return np.concatenate([T[..., :3, 3], quat_wxyz(T[..., :3, :3])], axis=-1)


def xyzwxyz_to_poses(x) -> np.ndarray:
    """Pose vectors (..., 7) xyz + wxyz → pose matrices (..., 4, 4)."""
    x = np.asarray(x, dtype=np.float64)
    T = np.tile(np.eye(4), (*x.shape[:-1], 1, 1))
    T[..., :3, :3] = quat_to_matrix(x[..., 3:])
    T[..., :3, 3] = x[..., :3]
    return T


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (..., 3) mapped by the pose ``T`` (4, 4)."""
    return points @ T[:3, :3].T + T[:3, 3]


def part_box(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre (3,) and extent (3,) of the axis-aligned box of ``points`` (P, 3), P ≥ 1."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    return (lo + hi) / 2, hi - lo


def part_boxes(points, part, n_parts: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`part_box` of each labelled part.

    Args:
        points: (n, 3). part: (n,) int part index per point.
        n_parts: number of parts P (default ``part.max() + 1``).

    Returns:
        centres (P, 3) and extents (P, 3); rows of parts without points are NaN.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    part = np.asarray(part).reshape(-1)
    if len(part) != len(points):
        raise ValueError(f"{len(points)} points but {len(part)} part labels")
    n_parts = int(part.max()) + 1 if n_parts is None and len(part) else int(n_parts or 0)
    centres = np.full((n_parts, 3), np.nan)
    extents = np.full((n_parts, 3), np.nan)
    for i in range(n_parts):
        sel = points[part == i]
        if len(sel):
            centres[i], extents[i] = part_box(sel)
    return centres, extents

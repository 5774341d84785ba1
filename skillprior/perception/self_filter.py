"""The robot's own pixels in a depth picture, from its URDF and joint states (no simulator).

A real robot's self filter: the PR2's visual meshes (:class:`skillprior.robot.body.RobotBody`)
are posed by forward kinematics at the recorded joints and rendered from the camera into a
depth image (:func:`render_depth`, a z-buffer rasteriser in numpy: pixel centres at integer +
0.5, the same pinhole as the sensor's intrinsics). A pixel of the measured depth is the robot's
(:func:`robot_pixels`) when some rendered robot depth within ``dilate_px`` pixels of it (the
lateral noise moves outlines by ~1 px) lies within ``tolerance`` metres of the measured one.
Pixels seeing something well behind the robot's outline (the table past the gripper) or in
front of it (an object between the camera and the arm) are kept.

API
---
* ``render_depth(triangles, T_base_camera, intrinsics, height, width, near=0.05) -> (H, W)``:
  optical-axis depth of the nearest triangle (``inf`` where none).
* ``SelfFilterConfig``: ``tolerance`` (m), ``dilate_px``.
* ``robot_pixels(depth, valid, robot_depth, config) -> (H, W) bool``.
* ``SelfFilter(body=None, config=None)``: ``mask(depth, valid, joints, T_base_camera,
  intrinsics)`` for one picture; ``render(joints, T_base_camera, intrinsics, height, width)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from skillprior.robot.body import RobotBody, pr2_body

__all__ = ["SelfFilter", "SelfFilterConfig", "render_depth", "robot_pixels"]

_CHUNK = 4_000_000  # candidate (triangle, pixel) pairs per pass


def render_depth(triangles: np.ndarray, T_base_camera: np.ndarray, intrinsics: np.ndarray,
                 height: int, width: int, near: float = 0.05) -> np.ndarray:
    """(H, W) float64 depth along the optical axis of the nearest of ``triangles`` (N, 3, 3)
    (``base`` frame) seen from the camera (``T_base_camera`` (4, 4), OpenCV axes; ``intrinsics``
    (3, 3)); ``inf`` where no triangle covers the pixel centre. Triangles with a vertex nearer
    than ``near`` are left out (they are at the lens: the head's own links)."""
    tri = np.asarray(triangles, dtype=np.float64)
    if tri.ndim != 3 or tri.shape[1:] != (3, 3):
        raise ValueError(f"triangles must be (N, 3, 3), got {tri.shape}")
    T = np.asarray(T_base_camera, dtype=np.float64)
    cam = (tri - T[:3, 3]) @ T[:3, :3]  # (N, 3, 3) camera coordinates
    z = cam[..., 2]
    keep = (z > near).all(axis=1)
    cam, z = cam[keep], z[keep]
    K = np.asarray(intrinsics, dtype=np.float64)
    u = K[0, 0] * cam[..., 0] / z + K[0, 2]
    v = K[1, 1] * cam[..., 1] / z + K[1, 2]
    # pixel (r, c) has its centre at (c + 0.5, r + 0.5): columns covered are ceil(u - 0.5)..
    c0 = np.maximum(np.ceil(u.min(axis=1) - 0.5), 0).astype(np.int64)
    c1 = np.minimum(np.floor(u.max(axis=1) - 0.5), width - 1).astype(np.int64)
    r0 = np.maximum(np.ceil(v.min(axis=1) - 0.5), 0).astype(np.int64)
    r1 = np.minimum(np.floor(v.max(axis=1) - 0.5), height - 1).astype(np.int64)
    area2 = (u[:, 1] - u[:, 0]) * (v[:, 2] - v[:, 0]) - (u[:, 2] - u[:, 0]) * (v[:, 1] - v[:, 0])
    on = (c1 >= c0) & (r1 >= r0) & (np.abs(area2) > 1e-12)
    idx = np.flatnonzero(on)
    nc = (c1 - c0 + 1)[idx]
    counts = nc * (r1 - r0 + 1)[idx]
    depth = np.full(height * width, np.inf)
    inv_z = 1.0 / z
    ends = np.cumsum(counts)
    start = 0
    while start < len(idx):
        stop = int(np.searchsorted(ends, (ends[start - 1] if start else 0) + _CHUNK, "right"))
        stop = max(stop, start + 1)
        sel = idx[start:stop]
        cnt = counts[start:stop]
        t = np.repeat(np.arange(len(sel)), cnt)
        k = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        ncs = nc[start:stop][t]
        cols = c0[sel][t] + k % ncs
        rows = r0[sel][t] + k // ncs
        px, py = cols + 0.5, rows + 0.5
        tu, tv, ta = u[sel][t], v[sel][t], area2[sel][t]
        w0 = ((tu[:, 1] - px) * (tv[:, 2] - py) - (tu[:, 2] - px) * (tv[:, 1] - py)) / ta
        w1 = ((tu[:, 2] - px) * (tv[:, 0] - py) - (tu[:, 0] - px) * (tv[:, 2] - py)) / ta
        w2 = 1.0 - w0 - w1
        inside = (w0 >= -1e-9) & (w1 >= -1e-9) & (w2 >= -1e-9)
        iz = inv_z[sel][t]
        zz = 1.0 / (w0 * iz[:, 0] + w1 * iz[:, 1] + w2 * iz[:, 2])
        np.minimum.at(depth, (rows * width + cols)[inside], zz[inside])
        start = stop
    return depth.reshape(height, width)


@dataclass(frozen=True)
class SelfFilterConfig:
    """``tolerance``: a measured depth this close (m) to the robot's rendered one is the
    robot's (the axial noise is ~1.5 mm at 1 m, the quantisation 3 mm; 2 cm also covers the
    URDF meshes' deviations from the real links); ``dilate_px``: how far (pixels) the rendered
    robot reaches sideways (2 px: 2.5 σ of the lateral noise)."""

    tolerance: float = 0.02
    dilate_px: int = 2

    def __post_init__(self) -> None:
        if not self.tolerance > 0:
            raise ValueError(f"tolerance must be > 0, got {self.tolerance!r}")
        if int(self.dilate_px) != self.dilate_px or self.dilate_px < 0:
            raise ValueError(f"dilate_px must be an integer >= 0, got {self.dilate_px!r}")


def robot_pixels(depth: np.ndarray, valid: np.ndarray, robot_depth: np.ndarray,
                 config: SelfFilterConfig | None = None) -> np.ndarray:
    """(H, W) bool: the valid pixels of ``depth`` (H, W) within ``tolerance`` of some rendered
    robot depth (``robot_depth`` (H, W), ``inf`` where no robot) within ``dilate_px`` pixels."""
    cfg = config or SelfFilterConfig()
    depth = np.asarray(depth, dtype=np.float64)
    robot = np.asarray(robot_depth, dtype=np.float64)
    if depth.shape != robot.shape or np.shape(valid) != depth.shape:
        raise ValueError(f"depth {depth.shape}, valid {np.shape(valid)} and robot_depth "
                         f"{robot.shape} must have the same shape")
    size = 2 * int(cfg.dilate_px) + 1
    low = ndimage.minimum_filter(robot, size=size, mode="constant", cval=np.inf)
    high = ndimage.maximum_filter(np.where(np.isfinite(robot), robot, -np.inf), size=size,
                                  mode="constant", cval=-np.inf)
    return (np.asarray(valid, bool) & np.isfinite(low) & (depth >= low - cfg.tolerance)
            & (depth <= high + cfg.tolerance))


class SelfFilter:
    """The robot's pixels of depth pictures from its body model at the recorded joints."""

    def __init__(self, body: RobotBody | None = None,
                 config: SelfFilterConfig | None = None) -> None:
        self.body = body or pr2_body()
        self.config = config or SelfFilterConfig()

    def render(self, joints: Mapping[str, float], T_base_camera: np.ndarray,
               intrinsics: np.ndarray, height: int, width: int) -> np.ndarray:
        """(H, W) the robot's rendered depth (``inf`` where none) at ``joints``."""
        return render_depth(self.body.triangles(joints), T_base_camera, intrinsics, height, width)

    def mask(self, depth: np.ndarray, valid: np.ndarray, joints: Mapping[str, float],
             T_base_camera: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
        """(H, W) bool: the robot's pixels of one measured ``depth`` (H, W) picture."""
        H, W = np.shape(depth)
        return robot_pixels(depth, valid, self.render(joints, T_base_camera, intrinsics, H, W),
                            self.config)

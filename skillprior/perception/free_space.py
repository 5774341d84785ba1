"""Free-space consistency: does a posed model agree with what the depth camera saw?

A depth pixel says that the space along its ray in front of the measured surface is empty. A
pose hypothesis that puts some of an object's points in that space (the camera saw *through*
where the hypothesis puts the object) is contradicted by the picture; points behind the
measured surface are hidden (by the object's own front, the hand, other objects) and say
nothing. :func:`see_through` counts, for the model's points posed by a hypothesis and
projected into one picture (:class:`DepthView`), the points the camera saw through and the
points it saw (the measured surface within ``margin`` of them):

* a point projecting outside the picture, behind the camera, onto an invalid pixel (no
  return) or onto an ``unknown`` pixel (the robot's own, which may hide the object: a gripper
  holding a tool covers its handle) counts for neither;
* seen through: every valid, known measured depth within ``radius_px`` pixels of the point's
  pixel lies more than ``margin`` behind the point (the depth is eroded sideways by
  ``radius_px`` so that an outline one pixel off does not count against a hypothesis, and a
  pixel next to an unknown or invalid one is not free space);
* seen: the measured depth at its pixel within ``margin`` of the point's.

:func:`free_space_score` sums them over several pictures (:class:`FreeSpaceScore`): its
``consistency``, the points seen less the points seen through as a share of all the posed
points (every point in every picture), is the pictures' net evidence for the hypothesis.

API
---
* ``DepthView(depth, valid, unknown, T_base_camera, intrinsics)``: one picture.
* ``see_through(points, view, margin=0.01, radius_px=2) -> (seen_through, seen, projected)``.
* ``free_space_score(points, views, margin=0.01, radius_px=2) -> FreeSpaceScore``
  (``through``, ``seen``, ``total``; ``see_through`` and ``consistency`` shares).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

__all__ = ["DepthView", "FreeSpaceScore", "free_space_score", "see_through"]


@dataclass(frozen=True)
class DepthView:
    """One depth picture: ``depth`` (H, W) metres along the optical axis, ``valid`` (H, W) bool
    (a return), ``unknown`` (H, W) bool (pixels that may hide anything: the robot's own),
    ``T_base_camera`` (4, 4, OpenCV axes) and ``intrinsics`` (3, 3; pixel centres at integer +
    0.5)."""

    depth: np.ndarray
    valid: np.ndarray
    unknown: np.ndarray
    T_base_camera: np.ndarray
    intrinsics: np.ndarray

    def __post_init__(self) -> None:
        shape = np.shape(self.depth)
        if len(shape) != 2 or np.shape(self.valid) != shape or np.shape(self.unknown) != shape:
            raise ValueError(f"depth {shape}, valid {np.shape(self.valid)} and unknown "
                             f"{np.shape(self.unknown)} must be the same (H, W)")
        if np.shape(self.T_base_camera) != (4, 4) or np.shape(self.intrinsics) != (3, 3):
            raise ValueError(f"T_base_camera must be (4, 4) and intrinsics (3, 3), got "
                             f"{np.shape(self.T_base_camera)} and {np.shape(self.intrinsics)}")

    def free_depth(self, radius_px: int) -> np.ndarray:
        """(H, W) the depth up to which every pixel within ``radius_px`` is known empty: the
        minimum of the measured depth over the window, 0 where the window holds an invalid or
        unknown pixel (cached per radius)."""
        cache = self.__dict__.setdefault("_free", {})
        if radius_px not in cache:
            known = np.asarray(self.valid, bool) & ~np.asarray(self.unknown, bool)
            d = np.where(known, np.asarray(self.depth, np.float64), 0.0)
            size = 2 * int(radius_px) + 1
            cache[radius_px] = ndimage.minimum_filter(d, size=size, mode="constant", cval=0.0)
        return cache[radius_px]


def see_through(points: np.ndarray, view: DepthView, margin: float = 0.01,
                radius_px: int = 2) -> tuple[int, int, int]:
    """(seen_through, seen, projected): of ``points`` (P, 3, ``base_link``), how many the
    camera saw through, how many it saw, and how many project into the picture onto a valid,
    known pixel (see the module docstring)."""
    if not margin > 0 or int(radius_px) != radius_px or radius_px < 0:
        raise ValueError(f"margin must be > 0 and radius_px an integer >= 0, got {margin!r}, "
                         f"{radius_px!r}")
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    T = np.asarray(view.T_base_camera, dtype=np.float64)
    cam = (pts - T[:3, 3]) @ T[:3, :3]
    z = cam[:, 2]
    front = z > 1e-6
    cam, z = cam[front], z[front]
    K = np.asarray(view.intrinsics, dtype=np.float64)
    H, W = np.shape(view.depth)
    col = np.floor(K[0, 0] * cam[:, 0] / z + K[0, 2]).astype(np.int64)
    row = np.floor(K[1, 1] * cam[:, 1] / z + K[1, 2]).astype(np.int64)
    inside = (col >= 0) & (col < W) & (row >= 0) & (row < H)
    row, col, z = row[inside], col[inside], z[inside]
    known = np.asarray(view.valid, bool)[row, col] & ~np.asarray(view.unknown, bool)[row, col]
    row, col, z = row[known], col[known], z[known]
    measured = np.asarray(view.depth, np.float64)[row, col]
    through = view.free_depth(int(radius_px))[row, col] > z + margin
    seen = np.abs(measured - z) <= margin
    return int(through.sum()), int(seen.sum()), len(z)


@dataclass(frozen=True)
class FreeSpaceScore:
    """Summed over pictures: ``through`` points the camera saw through, ``seen`` points it saw,
    of ``total`` posed points (every point of every picture)."""

    through: int
    seen: int
    total: int

    @property
    def see_through(self) -> float:
        """The share of all the posed points that were seen through (0 without points)."""
        return self.through / self.total if self.total else 0.0

    @property
    def consistency(self) -> float:
        """(seen − seen through) / total, in [−1, 1]: the pictures' net evidence for the pose
        (a pose that hides the object behind the robot, or outside the pictures, has little
        evidence either way; 0 without points)."""
        return (self.seen - self.through) / self.total if self.total else 0.0


def free_space_score(points: np.ndarray | Sequence[np.ndarray], views: Sequence[DepthView],
                     margin: float = 0.01, radius_px: int = 2) -> FreeSpaceScore:
    """:func:`see_through` of ``points`` (P, 3, ``base_link``: one pose for every view, or a
    list of them, one per view) summed over the pictures ``views``."""
    per_view = list(points) if isinstance(points, (list, tuple)) else [points] * len(views)
    if len(per_view) != len(views):
        raise ValueError(f"{len(per_view)} point sets for {len(views)} views")
    through = seen = total = 0
    for p, v in zip(per_view, views, strict=True):
        t, s, _ = see_through(p, v, margin, radius_px)
        through, seen, total = through + t, seen + s, total + len(np.asarray(p).reshape(-1, 3))
    return FreeSpaceScore(through, seen, total)

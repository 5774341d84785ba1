"""An object's model frame from its own segment: no simulator pose needed.

:func:`segment_frame` gives the frame a truth-free perception names an object's model in, from
the model's points (the extruded single-view model, ``base_link``) and the fitted table plane:

* origin: the centroid of the points projected onto the table plane (the footprint's centre,
  on the table);
* z: the table's normal (up);
* x: the principal direction of the projected points in the plane (2-D PCA), its sign chosen so
  that the projections' third moment along x is positive (the footprint's long tail, away from
  its bulk, towards +x: a knife's blade and handle differ, so its x points the same way along
  the knife in every demo); for a footprint without a principal direction (a cup: nearly round)
  or without skew the axis is whatever the PCA gives, and the frames of two demos may differ
  by a turn about z;
* y = z × x.

Everything downstream uses a model and its poses together (the part boxes are axis-aligned in
the task frame, ``base_link`` axes, not in the object frame), so features do not depend on this
choice; the part matching across demos compares part Gaussians in the object frame and so
relies on the frames agreeing between demos as far as the shape allows (above).
"""

from __future__ import annotations

import numpy as np

__all__ = ["segment_frame"]


def segment_frame(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(4, 4) ``T_base_model`` of the points (P, 3) ``base_link`` (P >= 3) on the table
    ``plane`` (4,) (unit normal up, offset: height ``n · p + d``); see the module docstring."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3 or not np.isfinite(pts).all():
        raise ValueError(f"points must be (P >= 3, 3) finite, got {pts.shape}")
    plane = np.asarray(plane, dtype=np.float64).reshape(4)
    n = plane[:3] / np.linalg.norm(plane[:3])
    d = plane[3] / np.linalg.norm(plane[:3])
    foot = pts - (pts @ n + d)[:, None] * n  # projections onto the plane
    origin = foot.mean(axis=0)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    uv = np.stack([(foot - origin) @ e1, (foot - origin) @ e2], axis=1)
    _, vecs = np.linalg.eigh(uv.T @ uv)
    a = vecs[:, 1]  # the largest eigenvalue's
    x = a[0] * e1 + a[1] * e2
    if np.sum(((foot - origin) @ x) ** 3) < 0:
        x = -x
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(n, x), n, origin
    return T

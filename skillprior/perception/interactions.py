"""Which points of two objects interact: close (within a distance) and with opposing normals;
the frames the interactions are looked for in (``subsample_frames``).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from scipy.spatial import cKDTree


def subsample_frames(time: np.ndarray, rate_hz: float = 1.0,
                     include_last: bool = True) -> np.ndarray:
    """Indices of the samples kept at ``rate_hz``: the first at or after t0 + n / rate_hz.

    time (T,) non-decreasing. With ``include_last`` the last sample is kept as well.
    """
    t = np.asarray(time, np.float64)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"time must be a non-empty 1-D array, got shape {t.shape}")
    if rate_hz <= 0:
        raise ValueError("rate_hz must be positive")
    targets = np.arange(t[0], t[-1] + 1e-9, 1.0 / rate_hz)
    idx = np.searchsorted(t, targets - 1e-9, side="left")
    idx = idx[idx < t.size]
    if include_last:
        idx = np.append(idx, t.size - 1)
    return np.unique(idx)


def interacting_points(points_a: np.ndarray, normals_a: np.ndarray, points_b: np.ndarray,
                       normals_b: np.ndarray, distance: float = 0.02,
                       normal_dot: float = -0.5, tree_b: cKDTree | None = None,
                       edges_a: np.ndarray | None = None,
                       edges_b: np.ndarray | None = None) -> np.ndarray:
    """(Pa,) bool: points of A within ``distance`` of a point of B with normals' dot < normal_dot.

    All arrays in one common frame (``base_link``); normals unit. ``edges_a`` / ``edges_b``
    (P, 3): a second normal per point, the outward edge direction of a thin structure
    (`skillprior.perception.local_features.edge_normals`; zero rows: none). A point on such an edge
    lies
    on two faces of the extruded shape, so a pair opposes when any of its normals do.
    """
    return interacting_pair(points_a, normals_a, points_b, normals_b, distance, normal_dot,
                             tree_b=tree_b, edges_a=edges_a, edges_b=edges_b)[0]


def interacting_pair(points_a: np.ndarray, normals_a: np.ndarray, points_b: np.ndarray,
                      normals_b: np.ndarray, distance: float, normal_dot: float,
                      tree_a: cKDTree | None = None, tree_b: cKDTree | None = None,
                      edges_a: np.ndarray | None = None, edges_b: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The interacting points of A with B (Pa,) and of B with A (Pb,), from one pair search
    (the relation is symmetric; see `interacting_points`)."""
    pa, pb = np.asarray(points_a, np.float64), np.asarray(points_b, np.float64)
    out_a, out_b = np.zeros(pa.shape[0], bool), np.zeros(pb.shape[0], bool)
    if pa.shape[0] == 0 or pb.shape[0] == 0:
        return out_a, out_b
    lo_a, hi_a = pa.min(0), pa.max(0)
    lo_b, hi_b = pb.min(0), pb.max(0)
    if np.any(lo_a - hi_b > distance) or np.any(lo_b - hi_a > distance):
        return out_a, out_b
    ta = tree_a if tree_a is not None else cKDTree(pa)
    tb = tree_b if tree_b is not None else cKDTree(pb)
    pairs = ta.sparse_distance_matrix(tb, distance, output_type="ndarray")
    if pairs.size == 0:
        return out_a, out_b
    i, j = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    na, nb = np.asarray(normals_a, np.float64), np.asarray(normals_b, np.float64)
    # a pair opposes when any of its normal combinations' inner products lies below normal_dot
    # (the smallest of them does); a zero row is no normal and never opposes. Each combination is
    # tested on the pairs where both its rows are real: all of them for the model normals, those
    # holding an edge point for an edge normal (few)
    side_a = [na] if edges_a is None else [na, np.asarray(edges_a, np.float64)]
    side_b = [nb] if edges_b is None else [nb, np.asarray(edges_b, np.float64)]
    real_a = [np.abs(u) @ np.ones(3) != 0 for u in side_a]  # (Pa,) per normal kind
    real_b = [np.abs(v) @ np.ones(3) != 0 for v in side_b]
    opposing = np.zeros(i.size, bool)
    for u, ru in zip(side_a, real_a, strict=True):
        for v, rv in zip(side_b, real_b, strict=True):
            if ru.all() and rv.all():
                opposing |= np.einsum("ni,ni->n", u[i], v[j]) < normal_dot
                continue
            k = np.flatnonzero(ru[i] & rv[j])
            if k.size:
                opposing[k] |= np.einsum("ni,ni->n", u[i[k]], v[j[k]]) < normal_dot
    out_a[i[opposing]] = True
    out_b[j[opposing]] = True
    return out_a, out_b


def interacting_gt_parts(gt_part: np.ndarray, interacting: np.ndarray | Iterable[int] | None,
                         min_share: float = 0.1) -> np.ndarray:
    """The gt part ids that interact (sorted).

    ``interacting`` is a (P,) bool mask of interacting points (a gt part interacts when it holds
    at least ``min_share`` of them, so that a few seed points spilling over an edge do not count),
    a sequence of gt ids (returned as given), or None (every gt id >= 0).
    """
    gt = np.asarray(gt_part, np.int64)
    if interacting is None:
        return np.unique(gt[gt >= 0])
    arr = np.asarray(list(interacting) if not isinstance(interacting, np.ndarray)
                     else interacting)
    if arr.dtype == bool:
        if arr.shape != gt.shape:
            raise ValueError(f"interacting mask must have shape {gt.shape}, got {arr.shape}")
        hits = gt[arr & (gt >= 0)]
        if hits.size == 0:
            return np.zeros(0, np.int64)
        ids, counts = np.unique(hits, return_counts=True)
        return ids[counts >= min_share * hits.size]
    return np.unique(arr.astype(np.int64))

"""Point-cloud helpers (numpy/scipy): voxel downsampling and normals from nearest neighbours."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def _sum_by(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """(n, 3) the rows of ``values`` (P, 3) summed per ``index`` (P,) in input order: what
    ``np.add.at`` gives, bit for bit (one float64 sum per column, the same order), faster."""
    return np.stack([np.bincount(index, weights=values[:, i], minlength=n) for i in range(3)],
                    axis=1)


def voxel_downsample(
    points: np.ndarray, voxel: float, normals: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """One point per occupied voxel: the mean of the points in it (and their mean normal).

    ``points``: (P, 3); ``voxel``: edge length in metres; ``normals``: optional (P, 3), averaged per
    voxel and renormalised. Returns ``(points (Q, 3), normals (Q, 3) or None)``, Q ≤ P, in the
    order of the voxels' integer coordinates (deterministic).
    """
    points = np.asarray(points, dtype=np.float64)
    if voxel <= 0:
        raise ValueError(f"voxel must be positive, got {voxel}")
    if len(points) == 0:
        return points.reshape(0, 3), None if normals is None else np.zeros((0, 3))
    keys = np.floor(points / voxel).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    out_points = _sum_by(inverse, points, len(counts)) / counts[:, None]
    if normals is None:
        return out_points, None
    nsum = _sum_by(inverse, np.asarray(normals, dtype=np.float64), len(counts))
    norm = np.linalg.norm(nsum, axis=1, keepdims=True)
    out_normals = np.divide(nsum, norm, out=np.zeros_like(nsum), where=norm > 1e-12)
    return out_points, out_normals


def estimate_normals(
    points: np.ndarray,
    k: int = 16,
    viewpoint: np.ndarray | None = None,
    reference: np.ndarray | None = None,
) -> np.ndarray:
    """(P, 3) unit normals of a cloud from PCA of each point's k nearest neighbours.

    The normal is the covariance's eigenvector of least eigenvalue. Its sign is chosen so that it
    points towards ``viewpoint`` ((3,), e.g. the camera centre in the cloud's frame; one point per
    cloud, or (P, 3) one per point), or, if ``reference`` ((P, 3) normals) is given instead, so that
    it agrees with the reference normal. With neither, the sign is arbitrary.
    """
    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    if n == 0:
        return np.zeros((0, 3))
    if n < 3:
        raise ValueError(f"need at least 3 points to estimate normals, got {n}")
    k = min(k, n)
    _, idx = cKDTree(points).query(points, k=k)
    neigh = points[idx]  # (P, k, 3)
    centred = neigh - neigh.mean(axis=1, keepdims=True)
    cov = np.einsum("pki,pkj->pij", centred, centred) / k
    _, vecs = np.linalg.eigh(cov)  # eigenvalues ascending
    normals = vecs[:, :, 0]
    if viewpoint is not None:
        towards = np.broadcast_to(np.asarray(viewpoint, dtype=np.float64), points.shape) - points
        flip = np.einsum("pi,pi->p", normals, towards) < 0
        normals[flip] *= -1
    elif reference is not None:
        flip = np.einsum("pi,pi->p", normals, np.asarray(reference, dtype=np.float64)) < 0
        normals[flip] *= -1
    return normals

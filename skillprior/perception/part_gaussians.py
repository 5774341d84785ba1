"""A part's Gaussian over [position, normal] and the Bhattacharyya kernel between parts.
"""

from __future__ import annotations

import numpy as np


def fit_part_gaussian(points: np.ndarray, normals: np.ndarray, mask: np.ndarray | None = None,
                      position_sigma: float = 0.025,
                      normal_sigma: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Mean (6,) and covariance (6, 6) of [position, normal] over the masked points.

    The maximum-likelihood covariance plus diag(position_sigma^2 x3, normal_sigma^2 x3): the
    paper's "additional covariance hyperparameters", read as standard deviations.
    """
    x = np.concatenate([np.asarray(points, np.float64), np.asarray(normals, np.float64)], axis=1)
    if mask is not None:
        x = x[np.asarray(mask, bool)]
    if x.shape[0] == 0:
        raise ValueError("cannot fit a Gaussian to an empty part")
    mean = x.mean(axis=0)
    d = x - mean
    cov = d.T @ d / x.shape[0]
    cov += np.diag([position_sigma**2] * 3 + [normal_sigma**2] * 3)
    return mean, cov


def bhattacharyya_matrix(means_a: np.ndarray, covs_a: np.ndarray, means_b: np.ndarray,
                         covs_b: np.ndarray) -> np.ndarray:
    """Bhattacharyya kernel ``int sqrt(p q) = exp(-D_B)`` between Gaussians: (A, B) in [0, 1].

    ``D_B = 1/8 d^T S^-1 d + 1/2 ln(det S / sqrt(det S1 det S2))``, ``S = (S1 + S2) / 2``,
    ``d = m1 - m2`` (Jebara & Kondor 2003's probability product kernel with rho = 1/2).
    means (A, d) / (B, d), covs (A, d, d) / (B, d, d), positive definite.
    """
    ma, ca = np.asarray(means_a, np.float64), np.asarray(covs_a, np.float64)
    mb, cb = np.asarray(means_b, np.float64), np.asarray(covs_b, np.float64)
    if ma.shape[0] == 0 or mb.shape[0] == 0:
        return np.zeros((ma.shape[0], mb.shape[0]))
    s = 0.5 * (ca[:, None] + cb[None, :])  # (A, B, d, d)
    diff = ma[:, None] - mb[None, :]  # (A, B, d)
    sol = np.linalg.solve(s, diff[..., None])[..., 0]
    maha = np.einsum("abi,abi->ab", diff, sol)
    _, ld = np.linalg.slogdet(s)
    _, lda = np.linalg.slogdet(ca)
    _, ldb = np.linalg.slogdet(cb)
    dist = maha / 8.0 + 0.5 * (ld - 0.5 * (lda[:, None] + ldb[None, :]))
    return np.exp(-np.maximum(dist, 0.0))


def bhattacharyya(mean1: np.ndarray, cov1: np.ndarray, mean2: np.ndarray,
                  cov2: np.ndarray) -> float:
    """Bhattacharyya kernel between two Gaussians (see `bhattacharyya_matrix`)."""
    m1, m2 = np.atleast_1d(mean1), np.atleast_1d(mean2)
    c1 = np.asarray(cov1, np.float64).reshape(m1.size, m1.size)
    c2 = np.asarray(cov2, np.float64).reshape(m2.size, m2.size)
    return float(bhattacharyya_matrix(m1[None], c1[None], m2[None], c2[None])[0, 0])

"""Full-covariance Gaussian mixtures fitted by EM: scikit-learn's algorithm, without its overhead.

3D GrabCut (`skillprior.perception.grabcut`) fits two small mixtures (three components, about
ten features) in every one of its iterations, thousands of fits per task. scikit-learn's
``GaussianMixture(covariance_type="full", init_params="kmeans", n_init=1)`` spends most of such
a fit on input validation, array-API dispatch and thread-pool checks rather than arithmetic
(profiled: 23 ms per fit of a few thousand points, of which well under 2 ms is arithmetic).
This module runs the same algorithm in plain NumPy, step for step:

* initialisation: k-means (scikit-learn's ``KMeans(n_clusters, n_init=1)``: the data centred,
  k-means++ seeding with ``2 + int(log k)`` local trials drawn from the same
  ``RandomState(seed)`` stream, Lloyd iterations until the labels repeat or the centres move less
  than ``1e-4`` of the mean feature variance, then one more assignment), its labels as the
  one-hot responsibilities;
* EM until the mean log-likelihood changes by less than ``tol`` (1e-3) or ``max_iter`` steps,
  with ``10 eps`` added to each component's weight and ``reg_covar`` to its covariance's
  diagonal, and precisions held as the Cholesky factors scikit-learn uses.

The same seed gives the same k-means labels and, up to floating-point rounding, the same
parameters (``tests/test_perception_mixture.py`` checks both against scikit-learn on real and
random clouds). Should k-means leave a cluster empty (duplicate points), where scikit-learn
relocates centres by a rule of its own, the fit is handed to scikit-learn itself.

API
---
* ``fit_gmm(X, n_components, reg_covar=1e-6, seed=0, tol=1e-3, max_iter=100) -> Mixture``;
  X (n, D) float64, n >= max(2, n_components).
  ``max_iter=0`` gives the k-means initialisation alone (each cluster's weight, mean and
  covariance, no EM step).
* ``hard_em_step(X, weighted_log_prob, reg_covar, min_weight=0) -> Mixture``: one hard-EM
  step from a current mixture (GrabCut's re-fit, Rother et al. 2004): each row of X (n, D) goes
  to its most likely component (the largest entry of its row of ``weighted_log_prob`` (n, K),
  the first on ties), and each component's weight, mean and covariance (+ ``reg_covar``) are
  those of its rows. Components left with no row are dropped, then, while the lightest weighs
  less than ``min_weight``, the lightest (the first on ties) is dropped and its rows re-assigned
  among the rest the same way. ``n_iter=1``, ``converged=False``.
* ``Mixture``: ``weights`` (K,), ``means`` (K, D), ``covariances`` (K, D, D), ``prec_chol``
  (K, D, D); ``score_samples(X) -> (n,)`` the log density of each row;
  ``converged`` and ``n_iter``.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np

__all__ = ["Mixture", "fit_gmm", "hard_em_step", "kmeans_labels", "logsumexp_rows"]

_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class Mixture:
    """A fitted Gaussian mixture with K full-covariance components over D features."""

    weights: np.ndarray  # (K,)
    means: np.ndarray  # (K, D)
    covariances: np.ndarray  # (K, D, D)
    prec_chol: np.ndarray  # (K, D, D), the upper factor U with U U^T = covariance^-1
    converged: bool
    n_iter: int

    def weighted_log_prob(self, X: np.ndarray) -> np.ndarray:
        """(n, K): log weight + log density of each component at each row of X (n, D)."""
        return _log_gauss(X, self.means, self.prec_chol) + np.log(self.weights)

    def score_samples(self, X: np.ndarray) -> np.ndarray:
        """(n,): the mixture's log density at each row of X (n, D)."""
        return logsumexp_rows(self.weighted_log_prob(X))


def _sq_dist(C: np.ndarray, X: np.ndarray, x_sq: np.ndarray) -> np.ndarray:
    """(m, n) squared distances as scikit-learn's ``_euclidean_distances`` computes them."""
    d = -2.0 * (C @ X.T)
    d += np.einsum("ij,ij->i", C, C)[:, None]
    d += x_sq[None, :]
    np.maximum(d, 0.0, out=d)
    return d


def _kmeans_pp(X: np.ndarray, k: int, x_sq: np.ndarray, rng: np.random.RandomState
               ) -> np.ndarray:
    """k-means++ centres (k, D), drawing from ``rng`` exactly as scikit-learn does."""
    n = X.shape[0]
    w = np.ones(n)
    trials = 2 + int(np.log(k))
    centres = np.empty((k, X.shape[1]))
    centres[0] = X[rng.choice(n, p=w / w.sum())]
    closest = _sq_dist(centres[0:1], X, x_sq)  # (1, n)
    pot = closest @ w
    for c in range(1, k):
        r = rng.uniform(size=trials) * pot
        cand = np.searchsorted(np.cumsum(w * closest), r)
        np.clip(cand, None, closest.size - 1, out=cand)
        d = _sq_dist(X[cand], X, x_sq)
        np.minimum(closest, d, out=d)
        cand_pot = d @ w.reshape(-1, 1)
        best = int(np.argmin(cand_pot))
        pot = cand_pot[best]
        closest = d[best]
        centres[c] = X[cand[best]]
    return centres


def _row_argmin(d: np.ndarray) -> np.ndarray:
    """(n,) index of each row's smallest entry of d (n, K), the first on ties (NumPy's
    axis-1 reductions are slow on few columns; K compares are not)."""
    best = d[:, 0].copy()
    idx = np.zeros(d.shape[0], np.int64)
    for j in range(1, d.shape[1]):
        better = d[:, j] < best
        best[better] = d[better, j]
        idx[better] = j
    return idx


def _row_max(a: np.ndarray) -> np.ndarray:
    out = a[:, 0].copy()
    for j in range(1, a.shape[1]):
        np.maximum(out, a[:, j], out=out)
    return out


def kmeans_labels(X: np.ndarray, k: int, rng: np.random.RandomState,
                  max_iter: int = 300, tol: float = 1e-4) -> np.ndarray | None:
    """Labels (n,) of scikit-learn's ``KMeans(k, n_init=1).fit(X)`` with ``rng`` as its
    random state; None when a cluster falls empty (scikit-learn relocates it by its own rule)."""
    n = X.shape[0]
    ones = np.ones(n)
    Xc = X - (ones @ X) / n
    x_sq = np.einsum("ij,ij->i", Xc, Xc)
    tol_abs = float((ones @ (Xc * Xc)).mean() / n * tol)  # mean variance (Xc is centred)
    centres = _kmeans_pp(Xc, k, x_sq, rng)
    labels_old = np.full(n, -1)
    strict = False
    cols = np.arange(k)[:, None]
    for _ in range(max_iter):
        labels = _row_argmin(np.einsum("ij,ij->i", centres, centres)[None, :]
                             - 2.0 * (Xc @ centres.T))
        onehot = (labels[None, :] == cols).astype(np.float64)  # (k, n)
        counts = onehot @ ones
        if np.any(counts == 0):
            return None
        new = (onehot @ Xc) / counts[:, None]
        shift = float(np.sum((new - centres) ** 2))
        centres = new
        if np.array_equal(labels, labels_old):
            strict = True
            break
        if shift <= tol_abs:
            break
        labels_old = labels
    if not strict:
        labels = _row_argmin(np.einsum("ij,ij->i", centres, centres)[None, :]
                             - 2.0 * (Xc @ centres.T))
    return labels


@functools.cache
def _block_sums(K: int, D: int) -> np.ndarray:
    """(K D, K) 0/1 matrix summing each of K blocks of D columns (a GEMM: NumPy's axis
    reductions over few columns are slow)."""
    b = np.kron(np.eye(K), np.ones((D, 1)))
    b.flags.writeable = False
    return b


def _log_gauss(X: np.ndarray, means: np.ndarray, prec_chol: np.ndarray) -> np.ndarray:
    """(n, K) log N(x; mean_k, cov_k) from the precisions' Cholesky factors."""
    K, D = means.shape
    U = prec_chol.transpose(1, 0, 2).reshape(D, K * D)  # [U_1 | ... | U_K]
    y = X @ U
    y -= np.einsum("kd,kde->ke", means, prec_chol).reshape(1, K * D)
    np.square(y, out=y)
    maha = y @ _block_sums(K, D)  # (n, K)
    log_det = np.sum(np.log(prec_chol.reshape(K, -1)[:, :: D + 1]), axis=1)
    return -0.5 * (D * _LOG_2PI + maha) + log_det


def logsumexp_rows(a: np.ndarray) -> np.ndarray:
    """log sum exp over axis 1: (n, K) -> (n,)."""
    amax = _row_max(a)
    return np.log(np.exp(a - amax[:, None]) @ np.ones(a.shape[1])) + amax


def _m_step(X: np.ndarray, resp: np.ndarray, reg_covar: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Weights' counts (K,), means (K, D), covariances and precision factors (K, D, D)."""
    n, D = X.shape
    K = resp.shape[1]
    ones = np.ones(n)
    nk = ones @ resp + 10 * np.finfo(np.float64).eps
    centre = (ones @ X) / n
    Xc = X - centre  # the covariances from centred moments (no cancellation at the offset)
    mc = (resp.T @ Xc) / nk[:, None]
    moments = np.stack([(Xc * resp[:, k:k + 1]).T @ Xc for k in range(K)])
    covs = moments / nk[:, None, None] - mc[:, :, None] * mc[:, None, :]
    covs[:, np.arange(D), np.arange(D)] += reg_covar
    try:
        chol = np.linalg.cholesky(covs)
    except np.linalg.LinAlgError as err:
        raise ValueError("a mixture component has an ill-defined covariance; increase "
                         "reg_covar") from err
    # the inverse of a lower factor is lower: exact zeros above the diagonal
    prec = np.tril(np.linalg.inv(chol)).transpose(0, 2, 1)
    return nk, mc + centre, covs, prec


def _sklearn_fit(X: np.ndarray, k: int, reg_covar: float, seed: int, tol: float,
                 max_iter: int) -> Mixture:
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import GaussianMixture

    g = GaussianMixture(n_components=k, covariance_type="full", reg_covar=reg_covar,
                        random_state=seed, max_iter=max_iter, tol=tol)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        g.fit(X)
    return Mixture(weights=g.weights_, means=g.means_, covariances=g.covariances_,
                   prec_chol=g.precisions_cholesky_, converged=bool(g.converged_),
                   n_iter=int(g.n_iter_))


def fit_gmm(X: np.ndarray, n_components: int, reg_covar: float = 1e-6, seed: int = 0,
            tol: float = 1e-3, max_iter: int = 100) -> Mixture:
    """EM fit of a K-component full-covariance mixture to X (n, D) (see the module docstring)."""
    X = np.ascontiguousarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"X must have shape (n, D), got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X contains non-finite values")
    k = int(n_components)
    if k < 1:
        raise ValueError(f"n_components must be at least 1, got {n_components}")
    if max_iter < 0:
        raise ValueError(f"max_iter must be non-negative, got {max_iter}")
    if X.shape[0] < max(2, k):
        raise ValueError(f"a {k}-component mixture needs at least {max(2, k)} rows, got "
                         f"{X.shape[0]}")
    if not reg_covar >= 0:
        raise ValueError(f"reg_covar must be non-negative, got {reg_covar}")
    n = X.shape[0]
    rng = np.random.RandomState(seed)
    if k == 1:
        labels = np.zeros(n, np.int64)  # scikit-learn's k-means draws nothing that matters
    else:
        labels = kmeans_labels(X, k, rng)
        if labels is None:
            return _sklearn_fit(X, k, reg_covar, seed, tol, max_iter)
    resp = np.zeros((n, k))
    resp[np.arange(n), labels] = 1.0
    nk, means, covs, prec = _m_step(X, resp, reg_covar)
    weights = nk / n
    lower = -np.inf
    converged = False
    it = 0
    while it < max_iter:
        it += 1
        prev = lower
        wlp = _log_gauss(X, means, prec) + np.log(weights)
        norm = logsumexp_rows(wlp)
        resp = np.exp(wlp - norm[:, None])
        nk, means, covs, prec = _m_step(X, resp, reg_covar)
        weights = nk / nk.sum()
        lower = float(np.ones(n) @ norm) / n
        if abs(lower - prev) < tol:
            converged = True
            break
    return Mixture(weights=weights, means=means, covariances=covs, prec_chol=prec,
                   converged=converged, n_iter=it)


def hard_em_step(X: np.ndarray, weighted_log_prob: np.ndarray, reg_covar: float,
                 min_weight: float = 0.0) -> Mixture:
    """One hard-EM step (see the module docstring): X (n, D), weighted_log_prob (n, K) of the
    current mixture at X's rows -> the re-estimated mixture (K' <= K components)."""
    X = np.ascontiguousarray(X, dtype=np.float64)
    wlp = np.asarray(weighted_log_prob, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] < 1:
        raise ValueError(f"X must have shape (n, D) with n >= 1, got {X.shape}")
    if wlp.ndim != 2 or wlp.shape[0] != X.shape[0] or wlp.shape[1] < 1:
        raise ValueError(f"weighted_log_prob must have shape ({X.shape[0]}, K), got {wlp.shape}")
    if np.isnan(wlp).any():
        raise ValueError("weighted_log_prob contains NaN")
    if not reg_covar >= 0:
        raise ValueError(f"reg_covar must be non-negative, got {reg_covar}")
    n = X.shape[0]
    keep = np.arange(wlp.shape[1])
    while True:
        assign = _row_argmin(-wlp[:, keep])
        counts = np.bincount(assign, minlength=keep.size)
        if np.any(counts == 0):
            keep = keep[counts > 0]
            continue
        if keep.size == 1 or counts.min() >= min_weight * n:
            break
        keep = np.delete(keep, int(np.argmin(counts)))
    resp = np.zeros((n, keep.size))
    resp[np.arange(n), assign] = 1.0
    nk, means, covs, prec = _m_step(X, resp, reg_covar)
    return Mixture(weights=nk / n, means=means, covariances=covs, prec_chol=prec,
                   converged=False, n_iter=1)

"""The clustering of an object's per-frame part estimates into its parts (spectral clustering
over the Bhattacharyya kernel; the number of clusters by :func:`_cluster_score`).
"""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.cluster import SpectralClustering

from skillprior.perception.part_gaussians import bhattacharyya_matrix, fit_part_gaussian
from skillprior.perception.part_sets import PartConfig


def _cluster_score(kernel: np.ndarray, assign: np.ndarray) -> float:
    """The paper's criterion of a clustering: the mean intra-cluster minus the mean
    inter-cluster kernel value. kernel (n, n) symmetric with unit diagonal, assign (n,) int.

    The intra-cluster values are the entries of the clusters' diagonal blocks of the kernel
    matrix, each estimate's value with itself (1) included; the inter-cluster values are the
    entries outside those blocks (none for one cluster: 0 is subtracted). One rule for every
    number of clusters: a singleton cluster's only intra value is its own 1. (Until
    2026-12-15 the diagonal was left out except when every cluster was a singleton, where the
    intra mean was set to 1: that one clustering was scored by another rule.) Means, not sums:
    with sums, intra minus inter is the sum of all values minus twice the inter sum, largest
    for one cluster whatever the kernel, so no number of clusters would ever be chosen.
    """
    same = assign[:, None] == assign[None, :]
    intra = float(kernel[same].mean())  # never empty: the diagonal
    inter = float(kernel[~same].mean()) if (~same).any() else 0.0
    return intra - inter


def cluster_estimates(masks: np.ndarray, points: np.ndarray, normals: np.ndarray,
                      config: PartConfig = PartConfig()) -> tuple[
                          np.ndarray, np.ndarray, np.ndarray, dict[int, float]]:
    """Merge n part estimates (n, P) bool into K parts.

    Returns (parts (K, P) bool, support (K,) int, assignment (n,) int of each estimate to its
    part or -1 when its cluster left an empty part, scores {n_clusters: score}). Parts are ordered
    by support, then size, both descending; a point in the majority of several clusters goes to
    the one where its share is largest.
    """
    m = np.asarray(masks, bool)
    n = m.shape[0]
    if n == 0:
        return np.zeros((0, m.shape[1]), bool), np.zeros(0, np.int64), np.zeros(0, np.int64), {}
    gauss = [fit_part_gaussian(points, normals, mk, config.position_sigma, config.normal_sigma)
             for mk in m]
    means = np.stack([g[0] for g in gauss])
    covs = np.stack([g[1] for g in gauss])
    kernel = bhattacharyya_matrix(means, covs, means, covs)
    kernel = 0.5 * (kernel + kernel.T)
    np.fill_diagonal(kernel, 1.0)

    scores: dict[int, float] = {}
    best_assign, best_score = np.zeros(n, np.int64), -np.inf
    for k in range(1, min(config.max_clusters, n) + 1):
        if k == 1:
            assign = np.zeros(n, np.int64)
        elif k == n:
            assign = np.arange(n)
        else:
            sc = SpectralClustering(n_clusters=k, affinity="precomputed",
                                    random_state=config.random_state)
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*not fully connected.*")
                assign = sc.fit_predict(kernel + 1e-12).astype(np.int64)
        s = _cluster_score(kernel, assign)
        scores[k] = s
        if s > best_score + 1e-9:
            best_score, best_assign = s, assign

    labels = np.unique(best_assign)
    share = np.stack([m[best_assign == c].mean(axis=0) for c in labels])  # (C, P)
    support = np.array([np.sum(best_assign == c) for c in labels])
    member = share > config.majority
    winner = np.argmax(np.where(member, share, -1.0), axis=0)
    parts = np.zeros_like(member)
    has = member.any(axis=0)
    parts[winner[has], np.nonzero(has)[0]] = True
    keep = parts.any(axis=1)
    order = sorted(np.nonzero(keep)[0], key=lambda c: (-support[c], -parts[c].sum(), c))
    relabel = {int(labels[c]): i for i, c in enumerate(order)}
    assignment = np.array([relabel.get(int(a), -1) for a in best_assign], np.int64)
    return parts[order], support[order].astype(np.int64), assignment, scores

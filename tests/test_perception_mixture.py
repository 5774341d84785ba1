"""The NumPy mixture fit (`skillprior.perception.mixture`) against scikit-learn's GaussianMixture,
the independent reference it reimplements: same k-means labels, same parameters and densities."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from sklearn.cluster import KMeans
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture

from skillprior.perception.grabcut import grabcut_features
from skillprior.perception.local_features import point_features
from skillprior.perception.mixture import fit_gmm, hard_em_step, kmeans_labels


def _box_features(n: int, seed: int) -> np.ndarray:
    """GrabCut features (n, 10) of points on a 12 x 8 x 5 cm box's faces, with model normals."""
    rng = np.random.default_rng(seed)
    half = np.array([0.06, 0.04, 0.025])
    p = rng.uniform(-half, half, size=(n, 3))
    axis = rng.integers(0, 3, n)
    sign = rng.choice([-1.0, 1.0], n)
    p[np.arange(n), axis] = sign * half[axis]
    nrm = np.zeros((n, 3))
    nrm[np.arange(n), axis] = sign
    return grabcut_features(point_features(p, nrm, k=16))


def _sklearn(X, k, seed):
    g = GaussianMixture(k, covariance_type="full", reg_covar=1.0, random_state=seed,
                        max_iter=200)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        g.fit(X)
    return g


@pytest.mark.parametrize("n,seed", [(40, 0), (400, 1), (1500, 2)])
def test_fit_matches_sklearn(n, seed):
    X = _box_features(n, seed)
    for k in (1, 2, 3):
        for rs in (0, 7):
            ours = fit_gmm(X, k, reg_covar=1.0, seed=rs, max_iter=200)
            ref = _sklearn(X, k, rs)
            assert ours.n_iter == ref.n_iter_
            np.testing.assert_allclose(ours.weights, ref.weights_, rtol=0, atol=1e-9)
            np.testing.assert_allclose(ours.means, ref.means_, rtol=0, atol=1e-8)
            np.testing.assert_allclose(ours.covariances, ref.covariances_, rtol=0, atol=1e-8)
            np.testing.assert_allclose(ours.score_samples(X), ref.score_samples(X),
                                       rtol=1e-10, atol=1e-9)


def test_kmeans_labels_match_sklearn():
    rng = np.random.default_rng(3)
    for trial in range(20):
        X = rng.normal(size=(int(rng.integers(5, 300)), 4)) * rng.uniform(0.1, 3.0, 4)
        k = int(rng.integers(2, 5))
        ours = kmeans_labels(X, k, np.random.RandomState(trial))
        ref = KMeans(k, n_init=1, random_state=np.random.RandomState(trial)).fit(X).labels_
        assert ours is not None
        np.testing.assert_array_equal(ours, ref)


def test_other_seed_gives_other_init():
    """The comparison above can fail: a different random state moves k-means on these data."""
    X = _box_features(400, 1)
    a = kmeans_labels(X, 3, np.random.RandomState(0))
    b = [kmeans_labels(X, 3, np.random.RandomState(s)) for s in range(1, 6)]
    assert any(not np.array_equal(a, x) for x in b)


def test_empty_cluster_falls_back_to_sklearn():
    """Two distinct rows and three clusters: k-means leaves one empty, the fit is handed to
    scikit-learn (its own relocation rule) and equals its answer."""
    X = np.repeat(np.array([[0.0, 0.0], [1.0, 0.0]]), [10, 1], axis=0)
    assert kmeans_labels(X, 3, np.random.RandomState(0)) is None
    ours = fit_gmm(X, 3, reg_covar=1.0, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        ref = _sklearn(X, 3, 0)
    np.testing.assert_allclose(ours.means, ref.means_, atol=1e-8)


def test_bad_input():
    with pytest.raises(ValueError, match="rows"):
        fit_gmm(np.zeros((2, 3)), 3)
    with pytest.raises(ValueError, match="non-finite"):
        fit_gmm(np.array([[0.0, np.nan], [1.0, 2.0], [3.0, 4.0]]), 1)
    with pytest.raises(ValueError, match="shape"):
        fit_gmm(np.zeros(5), 1)


def _wlp(assign: list[int], k: int) -> np.ndarray:
    """(n, k) log-probabilities: 0 at each row's ``assign``, -10 elsewhere."""
    w = np.full((len(assign), k), -10.0)
    w[np.arange(len(assign)), assign] = 0.0
    return w


def test_hard_em_step_by_hand():
    """Rows to their most likely component, then each component's weight, mean and (population)
    covariance + reg_covar from its rows, worked out by hand on 1-D and 2-D points."""
    X = np.array([[0.0], [1.0], [10.0], [12.0]])
    wlp = np.array([[0.0, -5.0], [-1.0, -2.0], [-3.0, -1.0], [-9.0, 0.0]])
    g = hard_em_step(X, wlp, reg_covar=0.1)
    np.testing.assert_allclose(g.weights, [0.5, 0.5])
    np.testing.assert_allclose(g.means, [[0.5], [11.0]])
    np.testing.assert_allclose(g.covariances, [[[0.25 + 0.1]], [[1.0 + 0.1]]])
    np.testing.assert_allclose(g.prec_chol[:, 0, 0], 1 / np.sqrt([0.35, 1.1]))
    # 2-D, one component of three rows: mean (1, 1), covariance of (0,0), (3,0), (0,3)
    Y = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0], [5.0, 5.0]])
    w = np.array([[0.0, -1.0], [0.0, -1.0], [0.0, -1.0], [-1.0, 0.0]])
    h = hard_em_step(Y, w, reg_covar=0.0)
    np.testing.assert_allclose(h.weights, [0.75, 0.25])
    np.testing.assert_allclose(h.means, [[1.0, 1.0], [5.0, 5.0]])
    np.testing.assert_allclose(h.covariances[0], [[2.0, -1.0], [-1.0, 2.0]], atol=1e-12)
    assert h.n_iter == 1 and not h.converged


def test_hard_em_step_drops_empty_and_light_components():
    X = np.arange(10, dtype=np.float64)[:, None]
    # component 1 gets no row: dropped, two components remain
    g = hard_em_step(X, _wlp([0] * 5 + [2] * 5, 3), reg_covar=1.0)
    np.testing.assert_allclose(g.means[:, 0], [2.0, 7.0])
    # component 2 holds one row of ten (0.1 < 0.2): dropped, its row (9) goes to component 0
    w = _wlp([0] * 4 + [1] * 5 + [2], 3)
    w[9] = [-1.0, -3.0, 0.0]
    g = hard_em_step(X, w, reg_covar=1.0, min_weight=0.2)
    np.testing.assert_allclose(g.weights, [0.5, 0.5])
    np.testing.assert_allclose(g.means[:, 0], [np.mean([0, 1, 2, 3, 9]), 6.0])
    # without the floor it stays
    assert hard_em_step(X, w, reg_covar=1.0).weights.size == 3
    # ties go to the first component
    tie = hard_em_step(X[:2], np.zeros((2, 2)), reg_covar=1.0)
    assert tie.weights.size == 1 and tie.means[0, 0] == 0.5
    with pytest.raises(ValueError, match="weighted_log_prob must have shape"):
        hard_em_step(X, np.zeros((9, 2)), reg_covar=1.0)


def test_fit_gmm_max_iter_zero_is_the_kmeans_clusters():
    """``max_iter=0``: each k-means cluster's share, mean and covariance, no EM step."""
    X = _box_features(300, 0)
    lab = kmeans_labels(X, 3, np.random.RandomState(0))
    g = fit_gmm(X, 3, reg_covar=1.0, seed=0, max_iter=0)
    for c in range(3):
        rows = X[lab == c]
        np.testing.assert_allclose(g.weights[c], rows.shape[0] / 300)
        np.testing.assert_allclose(g.means[c], rows.mean(0), atol=1e-10)
        np.testing.assert_allclose(g.covariances[c], np.cov(rows.T, bias=True)
                                   + np.eye(X.shape[1]), atol=1e-9)

"""The NumPy mixture fit (`skillprior.perception.mixture`) against scikit-learn's GaussianMixture,
the independent reference it reimplements: same k-means labels, same parameters and densities."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from sklearn.cluster import KMeans
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture

from skillprior.perception.geometry import point_features
from skillprior.perception.grabcut import grabcut_features
from skillprior.perception.mixture import fit_gmm, kmeans_labels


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

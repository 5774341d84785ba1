"""GrabCut's class weights (an option): a small part seeded on a uniform rod must not spread.

`skillprior.perception.grabcut`, "Why small parts spread": with two equally weighted models (the
default) a seed of a few dozen points at the end of a 20 cm rod (the screwdriver tip's case) takes
the shaft the rest's broad components model loosely, and re-fitting grows it along the shaft;
with each side weighted by its share of the points (``class_weights=True``) the part stays at the
rod's end. The default's growth of a distinct part from a small seed is
`tests/test_perception.py`'s ``test_grabcut_box_top_from_few_seeds``.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from skillprior.perception.grabcut import (
    UnaryCache,
    _unaries,
    energy,
    grabcut,
    grabcut_features,
    min_cut,
)
from skillprior.perception.local_features import knn_graph, point_features
from skillprior.perception.mixture import Mixture, fit_gmm, hard_em_step

ROD_LENGTH, ROD_RADIUS = 0.2, 0.006  # m, a screwdriver's shaft


def _rod(seed: int, n: int = 800):
    """(points, normals, distance from the tip end along the axis, seed mask): the seed is every
    point within 1 cm of the tip's centre (the end cap and the shaft's last few mm)."""
    m = trimesh.creation.cylinder(radius=ROD_RADIUS, height=ROD_LENGTH, sections=32)
    p, face = trimesh.sample.sample_surface(m, n, seed=seed)
    p = np.asarray(p)
    nrm = np.asarray(m.face_normals[face])
    tip = np.array([0.0, 0.0, ROD_LENGTH / 2])
    along = ROD_LENGTH / 2 - p[:, 2]
    return p, nrm, along, np.linalg.norm(p - tip, axis=1) < 0.01


def _segment(seed: int, class_weights: bool):
    p, n, along, s = _rod(seed)
    X = grabcut_features(point_features(p, n))
    res = grabcut(X, knn_graph(p), s, class_weights=class_weights)
    return res, along, s


@pytest.mark.parametrize("seed", range(3))
def test_small_seed_on_a_rod_stays_at_its_end(seed):
    res, along, s = _segment(seed, class_weights=True)
    assert 20 <= s.sum() <= 80 and along[s].max() < 0.01
    assert np.all(res.labels[s])
    # the part ends within 2 cm of the tip (the seed reaches 1 cm; the rod is 20 cm long)
    assert along[res.labels].max() < 0.02


def test_equal_weights_let_the_tip_spread_along_the_rod():
    """The old behaviour (sabotage check): equal weights carry the part far along the shaft."""
    reach = [along[res.labels].max() for res, along, _ in
             (_segment(seed, class_weights=False) for seed in range(3))]
    assert max(reach) > 0.05, reach


def test_class_weights_are_the_sides_log_shares():
    """The weighted unary differs from the equal-weight one by -log(n_l / N) on each side."""
    rng = np.random.default_rng(0)
    X = rng.normal(size=(200, 3))
    fg = np.zeros(200, bool)
    fg[:20] = True
    u0 = _unaries(X, fg, 3, 1.0, 0, 0.1, class_weights=False)
    u1 = _unaries(X, fg, 3, 1.0, 0, 0.1, class_weights=True)
    np.testing.assert_allclose(u1 - u0, np.broadcast_to(-np.log([0.9, 0.1]), u0.shape))


def test_a_shared_unary_cache_changes_no_result():
    """Runs from several seeds on one cloud sharing a `UnaryCache` give the labels, cut counts
    and energies of independent runs; a segmentation met again is not re-fitted."""
    p, n, _, _ = _rod(0)
    X = grabcut_features(point_features(p, n))
    edges = knn_graph(p)
    tip = np.array([0.0, 0.0, ROD_LENGTH / 2])
    seeds = [np.linalg.norm(p - tip, axis=1) < r for r in (0.008, 0.01, 0.012)]
    cache = UnaryCache(X)
    for s in seeds:
        alone = grabcut(X, edges, s, refit="kmeans")
        shared = grabcut(X, edges, s, cache=cache, refit="kmeans")
        np.testing.assert_array_equal(alone.labels, shared.labels)
        assert alone.n_iter == shared.n_iter and alone.energies == shared.energies
    misses = cache.misses
    again = grabcut(X, edges, seeds[0], cache=cache, refit="kmeans")
    assert cache.misses == misses and cache.hits >= again.n_iter
    with pytest.raises(ValueError, match="another feature matrix"):
        grabcut(X[:-1], knn_graph(p[:-1]), seeds[0][:-1], cache=cache)


def _side_fit(X: np.ndarray) -> Mixture:
    """The first mixture of a side: k-means alone (3 components, pruned below 0.1)."""
    for k in (3, 2, 1):
        g = fit_gmm(X, k, reg_covar=1.0, seed=0, max_iter=0)
        if k == 1 or g.weights.min() >= 0.1:
            return g
    raise AssertionError


@pytest.mark.parametrize("seed", range(2))
def test_warm_refit_is_rothers_loop(seed):
    """``refit="warm"`` is Rother et al.'s iteration, rebuilt here from the public pieces: the
    sides' mixtures from k-means, a cut, then per cut one `hard_em_step` of each side's previous
    mixture on its new points; the same labels, cut count and energies, and the same again."""
    p, n, _, s = _rod(seed)
    X = grabcut_features(point_features(p, n))
    edges = knn_graph(p)
    labels, mix, energies = s.copy(), None, []
    for _ in range(30):
        if mix is None:
            mix = [_side_fit(X[~labels]), _side_fit(X[labels])]
        else:
            mix = [hard_em_step(X[side], g.weighted_log_prob(X)[side], 1.0, 0.1)
                   for side, g in zip((~labels, labels), mix, strict=True)]
        u = np.stack([-g.score_samples(X) for g in mix], axis=1)
        u[s] = [1e9, 0.0]
        new = min_cut(u, edges)
        energies.append(energy(new, u, edges))
        if np.array_equal(new, labels):
            break
        labels = new
    res = grabcut(X, edges, s, refit="warm")
    np.testing.assert_array_equal(res.labels, labels)
    assert res.n_iter == len(energies) and res.converged
    np.testing.assert_allclose(res.energies, energies, rtol=1e-9)
    again = grabcut(X, edges, s, refit="warm")
    np.testing.assert_array_equal(again.labels, res.labels)
    assert again.energies == res.energies
    # the k-means re-fit is another algorithm: on these clouds its cut sequence differs
    old = grabcut(X, edges, s, refit="kmeans")
    assert old.energies != res.energies


def test_unknown_refit_is_refused():
    p, n, _, s = _rod(0, n=200)
    X = grabcut_features(point_features(p, n))
    with pytest.raises(ValueError, match="refit must be one of"):
        grabcut(X, knn_graph(p), s, refit="fresh")

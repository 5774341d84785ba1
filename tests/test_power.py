"""The scalings of Φ and W̃ against independent arithmetic and exact enumeration, the overflow
guard, and a small version of the power benchmark (scripts/bench_power.py)."""

import numpy as np
import pytest

from skillprior.ssvs import exact_inclusion_probs, select_features
from skillprior.ssvs.power import planted_problems, power_figures
from skillprior.ssvs.preprocess import DEFAULT_SCALING, SCALINGS, standardise


def small_problem(seed, m=6, n=5, k1=3):
    """Metre-valued features (spreads of a few cm) and one-for-one goal, noisy shape columns."""
    rng = np.random.default_rng(seed)
    phi = 0.2 + rng.uniform(0.01, 0.1, size=(m, 1)) * rng.normal(size=(m, n))
    y = np.zeros((n, k1))
    y[:, 0] = phi[0] - phi[2] + 0.005 * rng.normal(size=n)
    y[:, 1:] = 0.5 * phi[0][:, None] + 0.02 * rng.normal(size=(n, k1 - 1))
    prior = rng.uniform(0.1, 0.5, size=m)
    return phi, y + 0.3, prior


def numpy_scaled(phi, y, scaling):
    """The scaled problem, by hand in numpy (module docstring of ssvs.preprocess)."""
    pc = phi - phi.mean(1, keepdims=True)
    yc = y - y.mean(0, keepdims=True)
    u = y[:, 0].std()
    if scaling == "physical":
        return pc / u, yc / u
    if scaling == "column":
        return pc / phi.std(1, keepdims=True), yc / y.std(0, keepdims=True)
    if scaling == "component":
        return pc / phi.std(1, keepdims=True), yc / u
    if scaling == "centimetre":
        return pc * 100, yc * 100
    return pc, yc


@pytest.mark.parametrize("scaling", SCALINGS)
def test_scaling_matches_numpy_and_exact_enumeration_of_the_hand_scaled_problem(scaling):
    phi, y, prior = small_problem(0)
    ref_phi, ref_y = numpy_scaled(phi, y, scaling)
    p = standardise(phi, y, prior, scaling=scaling)
    np.testing.assert_allclose(p.phi[0].numpy(), ref_phi, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(p.w_target[0].numpy(), ref_y, rtol=1e-12, atol=1e-12)
    # the posterior of the hand-scaled problem, taken as it is ("raw" only centres it again)
    expected = exact_inclusion_probs(ref_phi, ref_y, prior, scaling="raw", grid_size=401)
    got = exact_inclusion_probs(phi, y, prior, scaling=scaling, grid_size=401)
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_the_scalings_give_different_posteriors():
    # Known-different: the option must reach the model (a no-op would make every row equal).
    phi, y, prior = small_problem(1)
    posts = {s: exact_inclusion_probs(phi, y, prior, scaling=s, grid_size=401) for s in SCALINGS}
    for a in SCALINGS:
        for b in SCALINGS:
            if a < b:
                assert np.abs(posts[a] - posts[b]).max() > 1e-3, (a, b)


def test_physical_keeps_weights_physical_and_ignores_the_units():
    phi, y, prior = small_problem(2)
    base = exact_inclusion_probs(phi, y, prior, scaling="physical", grid_size=401)
    # metres → millimetres, and a shift of every row and column: same posterior
    moved = exact_inclusion_probs(phi * 1000 + 3, y * 1000 - 7, prior, scaling="physical",
                                  grid_size=401)
    np.testing.assert_allclose(moved, base, atol=1e-9)
    # but one feature in other units than the goal is a different problem (column is blind to it)
    phi2 = phi.copy()
    phi2[0] *= 10
    assert abs(exact_inclusion_probs(phi2, y, prior, scaling="physical", grid_size=401)[0]
               - base[0]) > 1e-3
    col = exact_inclusion_probs(phi, y, prior, scaling="column", grid_size=401)
    np.testing.assert_allclose(
        exact_inclusion_probs(phi2, y, prior, scaling="column", grid_size=401), col, atol=1e-9)


def test_default_is_the_stated_rule():
    assert DEFAULT_SCALING == "physical"
    phi, y, prior = small_problem(3)
    np.testing.assert_allclose(standardise(phi, y, prior).w_target[0, :, 0].std(correction=0), 1.0)
    assert standardise(phi, y, prior).scaling == "physical"


def test_goal_unit_falls_back_when_the_goal_does_not_vary():
    phi, y, prior = small_problem(4)
    y[:, 0] = 0.25
    p = standardise(phi, y, prior, scaling="physical")
    rms = np.sqrt(np.mean(y[:, 1:].std(0) ** 2))
    np.testing.assert_allclose(p.w_std[0].numpy(), rms)
    y[:, :] = 0.1
    p = standardise(phi, y, prior, scaling="physical")
    assert float(p.w_std[0, 0]) == 1.0 and float(p.w_target.abs().max()) == 0.0


# --- overflow ---------------------------------------------------------------------------------
def test_huge_features_do_not_overflow_into_the_prior():
    """Before: std(phi * 1e200) overflowed, every feature counted as constant and every
    posterior equalled the prior. Now the per-row scalings see the same problem, and the
    physical one (features 1e200 times the goal's units) is a clear error."""
    phi, y, prior = small_problem(5)
    for scaling in ("column", "component"):
        base = exact_inclusion_probs(phi, y, prior, scaling=scaling, grid_size=401)
        huge = exact_inclusion_probs(phi * 1e200, y, prior, scaling=scaling, grid_size=401)
        np.testing.assert_allclose(huge, base, atol=1e-9)
        assert np.abs(huge - prior).max() > 0.01
        assert not standardise(phi * 1e200, y, prior, scaling=scaling).constant.any()
    both = exact_inclusion_probs(phi * 1e200, y * 1e200, prior, scaling="physical", grid_size=401)
    np.testing.assert_allclose(
        both, exact_inclusion_probs(phi, y, prior, scaling="physical", grid_size=401), atol=1e-9)
    with pytest.raises(ValueError, match=r"phi varies across the demos by .*same units"):
        select_features(phi * 1e200, y, prior, num_samples=10, warmup=0)
    with pytest.raises(ValueError, match="w_target varies"):
        standardise(phi, y * 1e200, prior, scaling="raw")


def test_unknown_scaling_is_rejected():
    phi, y, prior = small_problem(6)
    with pytest.raises(ValueError, match="scaling must be one of"):
        select_features(phi, y, prior, num_samples=10, warmup=0, scaling="zscore")
    with pytest.raises(ValueError, match="scaling must be one of"):
        exact_inclusion_probs(phi, y, prior, scaling=None)


@pytest.mark.parametrize("scaling", ["physical", "column"])
def test_sampler_matches_exact_enumeration_under_each_scaling(scaling):
    phi, y, prior = small_problem(7, m=7)
    exact = exact_inclusion_probs(phi, y, prior, scaling=scaling)
    res = select_features(phi, y, prior, scaling=scaling, num_chains=8, num_samples=1500, seed=1)
    # Monte Carlo error over sampler seeds 0-9: at most 0.0008 (physical), 0.0035 (column)
    assert np.abs(res.inclusion_prob.numpy() - exact).max() < 0.01, (res.inclusion_prob, exact)


@pytest.mark.parametrize("scaling", ["physical", "raw"])
def test_final_regression_is_least_squares_on_the_selected_features(scaling):
    # Independent reference: numpy's least squares with an intercept on the selected rows
    # (a unique solution when fewer features than N − 1 are selected), whatever the scaling.
    phi, y, prior = small_problem(8, m=6, n=12)
    prior[:] = 0.8  # something is selected whatever the data say
    res = select_features(phi, y, prior, num_samples=200, warmup=20, scaling=scaling, seed=2)
    sel = res.selected.numpy()
    assert 0 < sel.sum() < 11
    design = np.column_stack([np.ones(12), phi[sel].T])
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    np.testing.assert_allclose(res.weights.numpy()[sel], coef[1:], atol=1e-9)
    np.testing.assert_allclose(res.intercept.numpy(), coef[0], atol=1e-9)
    assert float(np.abs(res.weights.numpy()[~sel]).max(initial=0.0)) == 0.0


# --- power at small size ----------------------------------------------------------------------
def _power(n_demos, n_problems, scaling=DEFAULT_SCALING, permute=False, seed=0):
    pl = planted_problems(n_problems, n_demos, seed=seed)
    w = pl.w_target
    if permute:  # sabotage: the demos' targets no longer belong to their features
        rng = np.random.default_rng(seed)
        w = np.stack([wb[rng.permutation(n_demos)] for wb in w])
    prior = np.full(pl.relevant.shape, 0.1)
    res = select_features(pl.phi, w, prior, scaling=scaling, num_samples=400, warmup=100,
                          num_chains=2, seed=seed)
    return power_figures(res.inclusion_prob.numpy(), res.selected.numpy(), pl.relevant, prior)


def test_planted_generator_is_shaped_like_the_world():
    pl = planted_problems(4, 5, seed=1)
    assert pl.phi.shape == (4, 27, 5) and pl.w_target.shape == (4, 5, 5)
    assert (pl.relevant.sum(1) == 3).all()
    spread = pl.phi.std(-1, ddof=1)
    assert 0.001 < spread.min() and spread.max() < 0.5  # metres: mm to tens of cm
    again = planted_problems(4, 5, seed=1)
    assert np.array_equal(pl.w_target, again.w_target)
    with pytest.raises(ValueError, match="shape must be one of"):
        planted_problems(2, 5, shape="wobble")


def test_power_n5_relevant_features_gain_on_irrelevant_ones():
    fig = _power(5, 24)
    assert fig["relevant_minus_prior"] > fig["irrelevant_minus_prior"], fig


def test_power_n15_finds_planted_features_and_not_permuted_ones():
    fig = _power(15, 16, scaling="centimetre", seed=3)
    assert fig["recall"] >= 0.5 and fig["false_positive_rate"] < 0.02, fig
    sabotaged = _power(15, 16, scaling="centimetre", seed=3, permute=True)
    # measured: recall 0.02 (1 of 48) sabotaged; relevant shift -0.03 against +0.48
    assert sabotaged["recall"] < 0.1, sabotaged
    assert sabotaged["relevant_minus_prior"] < fig["relevant_minus_prior"] - 0.4


@pytest.mark.xfail(strict=True, reason="known: under the default 'physical' scaling the paper's "
                   "σ² prior (a = b = 5, mean 1.25 u², u = std w̃_0) claims a residual as large as "
                   "the goal's spread; bench_power measured recall 0.18-0.24 at N = 15")
def test_power_n15_default_scaling_meets_the_issue_requirement():
    fig = _power(15, 16, seed=3)
    assert fig["recall"] >= 0.5 and fig["false_positive_rate"] < 0.02, fig


def test_power_figures_by_hand():
    post = np.array([[0.9, 0.2, 0.05, 0.6]])
    sel = post > 0.5
    rel = np.array([[True, True, False, False]])
    f = power_figures(post, sel, rel, 0.1)
    assert f["relevant_minus_prior"] == pytest.approx(0.45)
    assert f["irrelevant_minus_prior"] == pytest.approx(0.225)
    assert f["recall"] == 0.5 and f["false_positive_rate"] == 0.5 and f["precision"] == 0.5
    with pytest.raises(ValueError, match="same shape"):
        power_figures(post, sel[:, :2], rel, 0.1)

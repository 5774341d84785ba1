"""SSVS: both Gibbs kernels against exact enumeration, their conditionals against the Pyro model's
own joint density, the MCMC contract, reproducibility and bad input."""

import numpy as np
import pyro
import pytest
import torch
from pyro import poutine
from pyro.infer import MCMC
from scipy.stats import multivariate_normal

from skillprior.ssvs import (
    CollapsedGibbs,
    Hyperparameters,
    PaperGibbs,
    exact_inclusion_probs,
    select_features,
    ssvs_model,
    sweeps,
)
from skillprior.ssvs.gibbs import centred_basis
from skillprior.ssvs.preprocess import standardise

HYPER = Hyperparameters()


def make_problem(seed, m=6, n=5, k1=5, relevant=(0, 2), noise=0.3, batch=()):
    rng = np.random.default_rng(seed)
    phi = rng.normal(size=(*batch, m, n))
    w = np.zeros((*batch, m, k1))
    for j in relevant:
        w[..., j, :] = rng.normal(size=k1) + np.sign(rng.normal())
    y = np.einsum("...mn,...mk->...nk", phi, w) + noise * rng.normal(size=(*batch, n, k1))
    prior = rng.uniform(0.1, 0.6, size=(*batch, m))
    return phi, y, prior


# --- exactness ------------------------------------------------------------------------------
@pytest.mark.parametrize("kernel", ["collapsed", "collapsed_per_problem"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_collapsed_kernel_matches_exact_enumeration(seed, kernel):
    """Both sweeps of the collapsed kernel: the lane sweep (default) and the per-problem one."""
    phi, y, prior = make_problem(seed, m=7)
    exact = exact_inclusion_probs(phi, y, prior)
    res = select_features(phi, y, prior, kernel=kernel, num_chains=16, num_samples=1500,
                          seed=seed)
    # Monte Carlo error (sampler seeds 0-19, either sweep): at most 0.013 for the
    # Rao-Blackwellised estimate and 0.017 for the vote's frequencies (problem 1 the worst)
    err = np.abs(res.inclusion_prob.numpy() - exact).max()
    assert err < 0.02, (res.inclusion_prob, exact)
    # the vote's frequencies are unbiased too, only noisier
    assert np.abs(res.inclusion_freq.numpy() - exact).max() < 0.03


@pytest.mark.parametrize("seed", [0, 3])
def test_paper_kernel_matches_exact_enumeration(seed):
    phi, y, prior = make_problem(seed, m=6)
    exact = exact_inclusion_probs(phi, y, prior)
    res = select_features(phi, y, prior, kernel="paper", num_chains=64, num_samples=3000,
                          seed=seed)
    err = np.abs(res.inclusion_prob.numpy() - exact).max()
    assert err < 0.03, (res.inclusion_prob, exact)


def test_exact_enumeration_reduces_to_prior_without_data_signal():
    # Features constant across demos carry no information: the posterior is the prior.
    rng = np.random.default_rng(5)
    phi = np.ones((4, 5)) * rng.normal(size=(4, 1))
    y = rng.normal(size=(5, 3))
    prior = np.array([0.2, 0.5, 0.7, 0.9])
    np.testing.assert_allclose(exact_inclusion_probs(phi, y, prior), prior, atol=1e-12)


def test_exact_enumeration_single_feature_against_quadrature():
    # M = 1: p(γ=1 | data) from two independent 1-D quadratures with scipy.integrate.quad.
    from scipy.integrate import quad
    from scipy.stats import invgamma

    phi, y, prior = make_problem(7, m=1, n=4, k1=2, relevant=(0,))
    prob = standardise(phi, y, prior)
    f = prob.phi[0, 0].numpy()
    yn = prob.w_target[0].numpy()

    def log_marginal(var):
        total = 0.0
        for k in range(yn.shape[1]):
            def integrand(s2, k=k):
                cov = s2 * np.eye(len(f)) + var * np.outer(f, f)
                return np.exp(multivariate_normal.logpdf(yn[:, k], cov=cov)) * invgamma.pdf(
                    s2, HYPER.a, scale=HYPER.b)
            total += np.log(quad(integrand, 0, np.inf, limit=200)[0])
        return total

    l1, l0 = log_marginal(HYPER.slab_var), log_marginal(HYPER.spike_var)
    p = prior[0]
    expected = 1 / (1 + (1 - p) / p * np.exp(l0 - l1))
    assert exact_inclusion_probs(phi, y, prior)[0] == pytest.approx(expected, abs=1e-8)


# --- conditionals against the model's own density ---------------------------------------------
def _model_log_joint(phi, y, prior, gamma, w, sigma2):
    data = {"gamma": gamma, "w": w, "sigma2": sigma2}
    trace = poutine.trace(poutine.condition(ssvs_model, data=data)).get_trace(phi, y, prior)
    return float(trace.log_prob_sum())


def _random_state(seed, m, k1):
    rng = np.random.default_rng(seed)
    gamma = torch.tensor(rng.integers(0, 2, size=(1, m, 1)), dtype=torch.float64)
    w = torch.tensor(rng.normal(scale=0.5, size=(1, m, k1)))
    sigma2 = torch.tensor(rng.uniform(0.3, 2.0, size=(1, 1, k1)))
    return gamma, w, sigma2


def test_paper_conditional_equals_model_density_ratio():
    phi, y, prior = make_problem(11, m=5)
    p = standardise(phi, y, prior)
    gamma, w, sigma2 = _random_state(3, 5, y.shape[-1])
    for j in range(5):
        g1, g0 = gamma.clone(), gamma.clone()
        g1[0, j, 0], g0[0, j, 0] = 1.0, 0.0
        expected = (_model_log_joint(p.phi, p.w_target, p.prior, g1, w, sigma2)
                    - _model_log_joint(p.phi, p.w_target, p.prior, g0, w, sigma2))
        logit = float(torch.logit(p.prior[0, j]))
        got = sweeps.paper_log_odds(w[0, j].numpy(), logit, HYPER.spike_var, HYPER.slab_var)
        assert got == pytest.approx(expected, abs=1e-9)


def _log_marginal_over_w(phi, y, prior, gamma, sigma2):
    """log p(γ, σ², w̃) = log p(γ, w*, σ², w̃) − log p(w* | γ, σ², w̃) for any w* (dense M×M)."""
    phi_np, y_np = phi[0].numpy(), y[0].numpy()
    var = np.where(gamma[0, :, 0].numpy() > 0.5, HYPER.slab_var, HYPER.spike_var)
    w_star = torch.zeros(1, phi.shape[1], y.shape[-1], dtype=torch.float64)
    log_cond = 0.0
    for k in range(y.shape[-1]):
        s2 = float(sigma2[0, 0, k])
        cov = np.linalg.inv(np.diag(1 / var) + phi_np @ phi_np.T / s2)
        mean = cov @ phi_np @ y_np[:, k] / s2
        log_cond += multivariate_normal.logpdf(w_star[0, :, k].numpy(), mean, cov)
    return _model_log_joint(phi, y, prior, gamma, w_star, sigma2) - log_cond


def test_collapsed_conditional_equals_model_density_ratio():
    phi, y, prior = make_problem(12, m=6)
    p = standardise(phi, y, prior)
    gamma, _, sigma2 = _random_state(4, 6, y.shape[-1])
    logit = torch.logit(p.prior[0]).numpy()
    for j in range(6):
        g1, g0 = gamma.clone(), gamma.clone()
        g1[0, j, 0], g0[0, j, 0] = 1.0, 0.0
        expected = (_log_marginal_over_w(p.phi, p.w_target, p.prior, g1, sigma2)
                    - _log_marginal_over_w(p.phi, p.w_target, p.prior, g0, sigma2))
        got = sweeps.collapsed_log_odds(
            p.phi[0].numpy(), p.w_target[0].T.contiguous().numpy(), gamma[0, :, 0].numpy().copy(),
            sigma2[0, 0].numpy().copy(), logit, HYPER.spike_var, HYPER.slab_var, j)
        assert got == pytest.approx(expected, abs=1e-8)


def test_pivoted_cholesky_factors_singular_matrices_like_numpy():
    rng = np.random.default_rng(0)
    for n, rank in ((2, 1), (5, 4), (5, 2), (9, 8), (4, 0)):
        g = rng.normal(size=(n, rank))
        a = g @ g.T  # PSD and singular, like Φᵀ D Φ after centring
        f, work = np.empty((n, n)), np.empty((n, n))
        got = sweeps.psd_factor(a, f, work)
        assert got == np.linalg.matrix_rank(a) == rank
        np.testing.assert_allclose(f @ f.T, a, atol=1e-12)
        assert float(np.abs(f[:, rank:]).max(initial=0.0)) == 0.0


# --- the kernels under pyro.infer.MCMC ----------------------------------------------------------
@pytest.mark.parametrize("kernel_cls", [CollapsedGibbs, PaperGibbs])
@pytest.mark.filterwarnings("ignore:num_chains=2 is more than available_cpu")
def test_kernels_run_under_pyro_mcmc(kernel_cls):
    phi, y, prior = make_problem(1, m=5, batch=(3,))
    p = standardise(phi, y, prior)
    pyro.set_rng_seed(0)
    mcmc = MCMC(kernel_cls(ssvs_model), num_samples=300, warmup_steps=50, num_chains=2,
                disable_progbar=True)
    mcmc.run(p.phi, p.w_target, p.prior)
    samples = mcmc.get_samples(group_by_chain=True)
    assert not torch.equal(samples["gamma"][0], samples["gamma"][1])  # chains differ
    assert samples["gamma"].shape == (2, 300, 3, 5, 1)
    assert samples["sigma2"].shape == (2, 300, 3, 1, 5)
    assert set(samples["gamma"].unique().tolist()) <= {0.0, 1.0}
    assert (samples["sigma2"] > 0).all()
    diag = mcmc.diagnostics()
    assert diag["gamma"]["r_hat"].shape == (3, 5, 1)
    assert 0 <= diag["flip_rate"]["chain 0"] <= 1
    # Rao-Blackwellised estimate from the saved conditional probabilities
    rb = samples["gamma_prob"].mean((0, 1))[..., 0]
    exact = torch.tensor(np.stack([exact_inclusion_probs(phi[i], y[i], prior[i])
                                   for i in range(3)]))
    if kernel_cls is CollapsedGibbs:  # the paper's kernel mixes too slowly for 2 short chains
        # measured 0.010 here (pyro seed 0), at most 0.021 over pyro seeds 0-9
        assert (rb - exact).abs().max() < 0.05


def test_collapsed_kernel_with_weights_is_exact_too():
    phi, y, prior = make_problem(2, m=6)
    p = standardise(phi, y, prior)
    reps = 16
    gen = torch.Generator().manual_seed(0)
    mcmc = MCMC(CollapsedGibbs(ssvs_model, generator=gen, sample_weights=True),
                num_samples=1500, warmup_steps=100, disable_progbar=True)
    mcmc.run(p.phi.repeat(reps, 1, 1), p.w_target.repeat(reps, 1, 1), p.prior.repeat(reps, 1))
    s = mcmc.get_samples()
    assert s["w"].shape == (1500, reps, 6, y.shape[-1])
    rb = s["gamma_prob"].mean((0, 1))[:, 0].numpy()
    assert np.abs(rb - exact_inclusion_probs(phi, y, prior)).max() < 0.03


def test_model_site_mismatch_is_reported():
    def other_model(phi, w_target, prior, s_hat=0.15, slab_ratio=50.0, a=5.0, b=5.0):
        pyro.sample("z", pyro.distributions.Normal(0.0, 1.0))

    phi, y, prior = make_problem(1, m=4, batch=(2,))
    p = standardise(phi, y, prior)
    with pytest.raises(ValueError, match="no sample site 'gamma'"):
        CollapsedGibbs(other_model).setup(0, p.phi, p.w_target, p.prior)


# --- select_features --------------------------------------------------------------------------
def test_same_seed_same_result_and_other_seed_differs():
    phi, y, prior = make_problem(3, m=8, batch=(4,))
    a = select_features(phi, y, prior, num_samples=200, warmup=20, seed=7)
    b = select_features(phi, y, prior, num_samples=200, warmup=20, seed=7)
    c = select_features(phi, y, prior, num_samples=200, warmup=20, seed=8)
    for field in ("inclusion_prob", "inclusion_freq", "selected", "weights", "intercept"):
        assert torch.equal(getattr(a, field), getattr(b, field)), field
    assert not torch.equal(a.inclusion_freq, c.inclusion_freq)


def test_global_rng_is_untouched():
    phi, y, prior = make_problem(3, m=5)
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    select_features(phi, y, prior, num_samples=50, warmup=5)
    assert torch.equal(torch.rand(3), expected)


def test_batch_shapes_and_numpy_input():
    phi, y, prior = make_problem(4, m=6, k1=3, batch=(2, 3))
    res = select_features(phi, y, prior, num_samples=100, warmup=10, num_chains=2)
    assert res.inclusion_prob.shape == (2, 3, 6)
    assert res.selected.dtype == torch.bool and res.selected.shape == (2, 3, 6)
    assert res.weights.shape == (2, 3, 6, 3) and res.intercept.shape == (2, 3, 3)
    assert res.r_hat.shape == (2, 3, 6)
    single = select_features(phi[1, 2], y[1, 2], prior[1, 2], num_samples=100, warmup=10,
                             num_chains=2)
    assert single.inclusion_prob.shape == (6,)


def test_clear_signal_is_selected_and_predicted():
    rng = np.random.default_rng(9)
    m, n, k1 = 10, 12, 5
    phi = rng.normal(size=(m, n))
    w = np.zeros((m, k1))
    w[3] = [0.5, -0.3, 0.2, 0.4, 0.1]
    y = 0.7 + phi.T @ w + 0.01 * rng.normal(size=(n, k1))
    # Unit-free data with sub-unit weights: per-column scaling. (Under the default "physical"
    # scaling weights of 0.1-0.5 lie between spike and slab and σ² ~ Inv-Gamma(5, 5) claims a
    # residual as large as w̃_0's spread: feature 3 is not selected; see tests/test_power.py.)
    res = select_features(phi, y, np.full(m, 0.1), scaling="column")
    assert res.selected.tolist() == [j == 3 for j in range(m)]
    np.testing.assert_allclose(res.weights[3].numpy(), w[3], atol=0.01)
    np.testing.assert_allclose(res.predict(phi.T).numpy(), y, atol=0.03)


def test_collapsed_kernel_is_more_accurate_than_papers_at_equal_budget():
    errs = {"collapsed": [], "paper": []}
    for seed in range(4):
        phi, y, prior = make_problem(20 + seed, m=7)
        exact = exact_inclusion_probs(phi, y, prior)
        for kernel in errs:
            res = select_features(phi, y, prior, kernel=kernel, seed=seed)
            errs[kernel].append(np.abs(res.inclusion_prob.numpy() - exact).max())
    assert np.mean(errs["collapsed"]) < 0.5 * np.mean(errs["paper"]), errs


def test_constant_feature_gets_its_prior_and_is_never_selected():
    phi, y, prior = make_problem(5, m=5)
    phi[1] = 0.42  # does not vary across demos
    prior[1] = 0.9
    res = select_features(phi, y, prior, num_samples=300, warmup=20)
    assert bool(res.constant[1]) and not bool(res.selected[1])
    assert float(res.inclusion_prob[1]) == pytest.approx(0.9)
    assert torch.isfinite(res.weights).all() and torch.isfinite(res.inclusion_prob).all()
    assert float(res.weights[1].abs().max()) == 0.0


def test_constant_target_column_gives_no_nan():
    phi, y, prior = make_problem(6, m=5)
    y[:, 2] = 1.5
    res = select_features(phi, y, prior, num_samples=100, warmup=10)
    assert torch.isfinite(res.inclusion_prob).all() and torch.isfinite(res.intercept).all()
    assert float(res.intercept[2]) == pytest.approx(1.5)


# --- bad input ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda p, y, q: (p[:, :4], y, q), "demos"),
        (lambda p, y, q: (p, y, q[:3]), "prior must have shape"),
        (lambda p, y, q: (np.where(np.arange(5) == 2, np.nan, p), y, q), "phi contains NaN"),
        (lambda p, y, q: (p, np.full_like(y, np.inf), q), "w_target contains NaN or inf"),
        (lambda p, y, q: (p, y, np.where(np.arange(6) == 0, 0.0, q)), "prior must lie"),
        (lambda p, y, q: (p, y, np.where(np.arange(6) == 0, 1.0, q)), "prior must lie"),
        (lambda p, y, q: (p[:, :1], y[:1], q), "N >= 2"),
        (lambda p, y, q: (p[0], y, q), "phi must be"),
        (lambda p, y, q: ("abc", y, q), "phi must be"),
    ],
)
def test_bad_input_is_rejected_with_a_clear_message(mutate, match):
    phi, y, prior = make_problem(0, m=6)
    args = mutate(phi, y, prior)
    with pytest.raises(ValueError, match=match):
        select_features(*args, num_samples=10, warmup=0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"s_hat": 0.0}, "s_hat"),
        ({"slab_ratio": -1.0}, "slab_ratio"),
        ({"slab_ratio": 0.5}, "slab_ratio must be > 1"),
        ({"a": 0}, "a must be"),
        ({"b": float("nan")}, "b must be"),
        ({"num_samples": 0}, "num_samples"),
        ({"warmup": -1}, "warmup"),
        ({"num_chains": 1.5}, "num_chains"),
        ({"kernel": "hmc"}, "kernel must be one of"),
    ],
)
def test_bad_settings_are_rejected(kwargs, match):
    phi, y, prior = make_problem(0, m=4)
    base = {"num_samples": 10, "warmup": 0}
    with pytest.raises(ValueError, match=match):
        select_features(phi, y, prior, **{**base, **kwargs})


def test_rank_one_conditionals_agree_with_dense_algebra():
    """flip_log_lik_ratio (Cholesky factors, determinant lemma, Sherman-Morrison) against numpy's
    log-determinants and solves of the two covariances, for each feature of a random state."""
    phi, y, prior = make_problem(13, m=7)
    p = standardise(phi, y, prior)
    f, yt = p.phi[0].numpy(), p.w_target[0].T.contiguous().numpy()
    rng = np.random.default_rng(1)
    gamma = rng.integers(0, 2, 7).astype(float)
    sigma2 = rng.uniform(0.3, 2.0, yt.shape[0])
    k1, n = yt.shape
    _, chol, dinv, zs = sweeps._problem_factors(f, yt, gamma, sigma2, HYPER.spike_var,
                                                 HYPER.slab_var)

    def log_lik(var):
        a = f.T @ (var[:, None] * f)
        total = 0.0
        for k in range(k1):
            c = sigma2[k] * np.eye(n) + a
            total -= 0.5 * (np.linalg.slogdet(c)[1] + yt[k] @ np.linalg.solve(c, yt[k]))
        return total

    var = np.where(gamma > 0.5, HYPER.slab_var, HYPER.spike_var)
    span = HYPER.slab_var - HYPER.spike_var
    for j in range(7):
        delta = span if gamma[j] < 0.5 else -span
        moved = var.copy()
        moved[j] += delta
        got = sweeps.flip_log_lik_ratio(f[j], chol, dinv, zs, delta, np.empty((n, k1)),
                                         np.empty(k1), np.empty(k1))
        assert got == pytest.approx(log_lik(moved) - log_lik(var), abs=1e-10)
    # sabotage: the same formula with a wrong δ is far off
    wrong = sweeps.flip_log_lik_ratio(f[0], chol, dinv, zs, 0.5 * span, np.empty((n, k1)),
                                       np.empty(k1), np.empty(k1))
    moved = var.copy()
    moved[0] += span if gamma[0] < 0.5 else -span
    assert abs(wrong - (log_lik(moved) - log_lik(var))) > 1e-3


def sigma2_conditional_mean(f, yt, gamma, sigma2, hyper=HYPER):
    """E[σ_k²'] of the collapsed σ² step, closed form: f (M, N), yt (K1, N), gamma (M,), sigma2
    (K1,) → (K1,), under ``hyper`` (the caller's :class:`Hyperparameters`). With A = Φᵀ R Φ (R
    the prior variances) and C_k = σ_k² I + A,
    ε_k ~ N(σ² C⁻¹ w̃_k, σ² I − σ⁴ C⁻¹) and E[σ_k²'] = (b + ½ E‖ε_k‖²) / (a + N/2 − 1),
    E‖ε‖² = ‖mean‖² + tr(cov). Shared with tests/test_ssvs_lanes.py."""
    k1, n = yt.shape
    a = f.T @ (np.where(gamma > 0.5, hyper.slab_var, hyper.spike_var)[:, None] * f)
    expected = np.empty(k1)
    for k in range(k1):
        prec = np.linalg.inv(sigma2[k] * np.eye(n) + a)
        mean = sigma2[k] * prec @ yt[k]
        cov = sigma2[k] * np.eye(n) - sigma2[k] ** 2 * prec
        expected[k] = (hyper.b + 0.5 * (mean @ mean + np.trace(cov))) / (hyper.a + n / 2 - 1)
    return expected


def test_collapsed_sigma2_step_has_the_exact_conditional_mean():
    """σ_k² | γ, σ², w̃ by the collapsed sweep (noise ε_k through the pivoted factor and Woodbury)
    against the closed form: ε_k ~ N(σ² C⁻¹ w̃_k, σ² I − σ⁴ C⁻¹), so
    E[σ_k²'] = (b + ½ E‖ε_k‖²) / (a + N/2 − 1) with E‖ε‖² = ‖mean‖² + tr(cov)."""
    phi, y, prior = make_problem(14, m=6)
    p = standardise(phi, y, prior)
    f, yt = p.phi[0].numpy(), p.w_target[0].T.contiguous().numpy()
    gamma = np.array([1.0, 0, 1, 0, 0, 0])
    sigma2 = np.array([0.4, 0.9, 1.6, 0.7, 2.5])
    n = yt.shape[1]
    expected = sigma2_conditional_mean(f, yt, gamma, sigma2)
    count = 40000
    draws = sweeps.collapsed_sigma2_draws(f, yt, gamma, sigma2, HYPER.a + n / 2, HYPER.b,
                                           HYPER.spike_var, HYPER.slab_var, 12345, count)
    se = draws.std(0) / np.sqrt(count)
    assert np.all(np.abs(draws.mean(0) - expected) < 4 * se), (draws.mean(0), expected, se)
    # sabotage: the prior's rate alone (ε ignored) is many standard errors away
    assert np.all(np.abs(HYPER.b / (HYPER.a + n / 2 - 1) - expected) > 10 * se)


def test_centred_problems_run_in_n_minus_1_dimensions_with_the_same_conditionals():
    phi, y, prior = make_problem(15, m=6)
    p = standardise(phi, y, prior)
    kernel = CollapsedGibbs(ssvs_model)
    kernel.setup(0, p.phi, p.w_target, p.prior)
    assert kernel._phi.shape == (1, 6, 4) and kernel._y.shape == (1, 5, 4)
    shifted = CollapsedGibbs(ssvs_model)
    shifted.setup(0, p.phi + 0.3, p.w_target, p.prior)  # Φ's rows no longer sum to zero
    assert shifted._phi.shape == (1, 6, 5)
    basis = centred_basis(5)
    np.testing.assert_allclose((basis.T @ basis).numpy(), np.eye(4), atol=1e-15)
    np.testing.assert_allclose(basis.sum(0).numpy(), 0.0, atol=1e-15)
    rng = np.random.default_rng(2)
    gamma = rng.integers(0, 2, 6).astype(float)
    sigma2 = rng.uniform(0.3, 2.0, 5)
    logit = torch.logit(p.prior[0]).numpy()
    full = (p.phi[0].numpy(), p.w_target[0].T.contiguous().numpy())
    for j in range(6):
        args = (gamma, sigma2, logit, HYPER.spike_var, HYPER.slab_var, j)
        assert sweeps.collapsed_log_odds(kernel._phi[0], kernel._y[0], *args) == pytest.approx(
            sweeps.collapsed_log_odds(*full, *args), abs=1e-10)
    # sabotage: dropping a direction the data does use changes the conditionals
    cut = (full[0][:, :4].copy(), full[1][:, :4].copy())
    assert max(abs(sweeps.collapsed_log_odds(*cut, gamma, sigma2, logit, HYPER.spike_var,
                                              HYPER.slab_var, j)
                   - sweeps.collapsed_log_odds(*full, gamma, sigma2, logit, HYPER.spike_var,
                                                HYPER.slab_var, j)) for j in range(6)) > 1e-3


def test_min_feature_std_treats_tiny_variation_as_constant():
    phi, y, prior = make_problem(8, m=5)
    phi[2] = 0.3 + 1e-4 * np.random.default_rng(0).normal(size=phi.shape[1])
    prior[2] = 0.95  # the vote would keep it on the prior alone
    loose = select_features(phi, y, prior, num_samples=200, warmup=20)
    strict = select_features(phi, y, prior, num_samples=200, warmup=20, min_feature_std=1e-3)
    assert not bool(loose.constant[2]) and bool(strict.constant[2])
    assert not bool(strict.selected[2]) and float(strict.weights[2].abs().max()) == 0.0
    with pytest.raises(ValueError, match="min_feature_std"):
        select_features(phi, y, prior, num_samples=10, warmup=0, min_feature_std=-1.0)


def test_parallel_and_serial_runs_are_distinct_compiled_functions():
    """numba caches compiled code per Python function, whatever the flags: a loop compiled both
    serially and with parallel=True shares one cache entry, and a later process loads whichever
    was compiled first. Each batch loop must therefore be a function of its own."""
    pairs = [(sweeps._collapsed_serial, sweeps._collapsed_parallel),
             (sweeps._paper_serial, sweeps._paper_parallel)]
    for serial, parallel in pairs:
        assert serial.py_func is not parallel.py_func
        assert serial.py_func.__qualname__ != parallel.py_func.__qualname__
        assert parallel.targetoptions.get("parallel") and not serial.targetoptions.get("parallel")


def _run_args(kernel, b, m=6, n=5, k1=3, sweeps=30, seed=7):
    rng = np.random.default_rng(seed)
    phi = rng.normal(size=(b, m, n))
    y = rng.normal(size=(b, k1, n))
    logit = rng.normal(size=(b, m))
    keys = np.random.default_rng(seed + 1).integers(0, 2**62, sweeps)
    state = [np.ones((b, m)), np.ones((b, k1)), np.zeros((b, m, k1)), np.empty((b, m)),
             np.zeros((b, m)), np.zeros((b, m)), np.zeros(b, np.int64)]
    g, s2, w, prob, gs, ps, fl = state
    h = (HYPER.spike_var, HYPER.slab_var, HYPER.a, HYPER.b)
    if kernel == "collapsed":
        return (phi, y, logit, g, s2, *h, keys, 5, False, w, prob, gs, ps, fl), state
    return (phi, y, logit, g, s2, w, *h, keys, 5, prob, gs, ps, fl), state


@pytest.mark.parametrize("kernel", ["collapsed", "paper"])
def test_parallel_runs_give_the_serial_results(kernel):
    """Each problem draws from its own stream (keyed by its index in the batch): the parallel
    loop gives the serial loop's results exactly, and the first 35 problems of a batch of 70 get
    what they get as a batch of their own."""
    serial = getattr(sweeps, f"_{kernel}_serial")
    parallel = getattr(sweeps, f"_{kernel}_parallel")
    args_s, out_s = _run_args(kernel, 70)
    args_p, out_p = _run_args(kernel, 70)
    serial(*args_s)
    parallel(*args_p)
    for a, b in zip(out_s, out_p, strict=True):
        np.testing.assert_array_equal(a, b)
    assert out_s[4].sum() > 0 and out_s[6].sum() > 0  # sums were taken, γ moved
    args_h, _ = _run_args(kernel, 70)
    args_h = tuple(x[:35] if isinstance(x, np.ndarray) and x.shape[:1] == (70,) else x
                   for x in args_h)
    parallel(*args_h)
    np.testing.assert_array_equal(args_h[3], out_s[0][:35])  # γ after the run
    assert sweeps.runs_in_parallel(35, 30) and not sweeps.runs_in_parallel(35, 1)
    assert not sweeps.runs_in_parallel(1, 10_000)


def _sequential_sum(samples):
    total = torch.zeros_like(samples[0])
    for s in samples:  # in sweep order, as the compiled run adds them
        total = total + s
    return total


@pytest.mark.parametrize(("kernel_cls", "kw"), [(CollapsedGibbs, {}),
                                                (CollapsedGibbs, {"sweep": "per_problem"}),
                                                (CollapsedGibbs, {"sample_weights": True}),
                                                (PaperGibbs, {})])
def test_pyro_mcmc_and_the_compiled_run_give_the_same_draws(kernel_cls, kw):
    """MCMC(kernel).run (one sweep per ``sample``, Python between sweeps) and
    kernel.run_sweeps (every sweep in one compiled call) draw the same chain for the same seed:
    the same sums of γ and p(γ_j = 1 | ·), bit for bit, and the same final state. 40 problems:
    the per-sweep calls take the serial loop, the whole run the parallel one."""
    phi, y, prior = make_problem(3, m=6, batch=(40,))
    p = standardise(phi, y, prior)
    args = (p.phi, p.w_target, p.prior)
    assert not sweeps.runs_in_parallel(40, 1) and sweeps.runs_in_parallel(40, 75)
    mcmc = MCMC(kernel_cls(ssvs_model, generator=torch.Generator().manual_seed(5), **kw),
                num_samples=60, warmup_steps=15, disable_progbar=True)
    mcmc.run(*args)
    s = mcmc.get_samples()
    fast = kernel_cls(ssvs_model, generator=torch.Generator().manual_seed(5), **kw).run_sweeps(
        15, 60, *args)
    assert torch.equal(fast.gamma_sum, _sequential_sum(s["gamma"][..., 0]))
    assert torch.equal(fast.prob_sum, _sequential_sum(s["gamma_prob"][..., 0]))
    for site in ("gamma", "sigma2", "gamma_prob", *(("w",) if "w" in s else ())):
        assert torch.equal(fast.state[site], s[site][-1]), site
    other = kernel_cls(ssvs_model, generator=torch.Generator().manual_seed(6), **kw).run_sweeps(
        15, 60, *args)
    assert not torch.equal(other.prob_sum, fast.prob_sum)  # the seed decides the draws


def test_select_features_with_the_progress_bar_gives_the_same_result():
    phi, y, prior = make_problem(4, m=6, batch=(3,))
    quiet = select_features(phi, y, prior, num_samples=80, warmup=10, num_chains=2, seed=2)
    shown = select_features(phi, y, prior, num_samples=80, warmup=10, num_chains=2, seed=2,
                            progress=True)
    for field in ("inclusion_prob", "inclusion_freq", "selected", "weights", "r_hat"):
        assert torch.equal(getattr(quiet, field), getattr(shown, field)), field


def test_run_sweeps_checks_its_counts():
    kernel = CollapsedGibbs(ssvs_model)
    p = standardise(*make_problem(0, m=4))
    with pytest.raises(ValueError, match="num_samples"):
        kernel.run_sweeps(0, 0, p.phi, p.w_target, p.prior)
    with pytest.raises(ValueError, match="warmup_steps"):
        kernel.run_sweeps(-1, 5, p.phi, p.w_target, p.prior)

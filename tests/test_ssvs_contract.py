"""The Gibbs kernels keep Pyro's ``MCMCKernel`` contract: initial values, per-chain random
streams in Pyro's worker processes, the model read from its own sites, bad input refused with a
message naming it; σ²'s degrees of freedom agree between enumeration and both samplers."""

import itertools

import numpy as np
import pyro
import pyro.distributions as dist
import pytest
import torch
import torch.multiprocessing
from pyro.infer import MCMC
from scipy.integrate import quad
from scipy.stats import invgamma, multivariate_normal

from skillprior.ssvs import (
    CollapsedGibbs,
    Hyperparameters,
    PaperGibbs,
    exact_inclusion_probs,
    exact_sigma2_mean,
    select_features,
    ssvs_model,
)
from skillprior.ssvs.gibbs import centred_basis, read_model, ssvs_problem
from skillprior.ssvs.preprocess import standardise

KERNELS = [CollapsedGibbs, PaperGibbs]


def problem(seed=0, b=2, m=4, n=5, k1=3):
    rng = np.random.default_rng(seed)
    phi, y = rng.normal(size=(b, m, n)), rng.normal(size=(b, n, k1))
    prior = rng.uniform(0.2, 0.6, size=(b, m))
    p = standardise(phi, y, prior, scaling="column")
    return p.phi, p.w_target, p.prior


def run(kernel, args, num_samples=20, warmup=0, **kw):
    mcmc = MCMC(kernel, num_samples=num_samples, warmup_steps=warmup, disable_progbar=True, **kw)
    mcmc.run(*args)
    return mcmc


# --- initial values ----------------------------------------------------------------------------
@pytest.mark.parametrize("kernel_cls", KERNELS)
def test_initial_params_are_used(kernel_cls):
    args = problem()
    b, m, _ = args[0].shape
    k1 = args[1].shape[-1]
    gamma = torch.zeros(b, m, 1, dtype=torch.float64)
    gamma[:, 2] = 1.0
    given = {"gamma": gamma,
             "sigma2": torch.full((b, 1, k1), 3.5, dtype=torch.float64)}
    kernel = kernel_cls(ssvs_model)
    kernel.initial_params = given
    kernel.setup(0, *args)
    for name, value in given.items():
        assert torch.equal(kernel.initial_params[name], value), name
    # through MCMC: a start at the defaults given explicitly reproduces the default run, a start
    # elsewhere does not (same generator seed both times)
    defaults = {"gamma": torch.ones(b, m, 1, dtype=torch.float64),
                "sigma2": torch.ones(b, 1, k1, dtype=torch.float64)}

    def first_draws(initial):
        gen = torch.Generator().manual_seed(1)
        mcmc = run(kernel_cls(ssvs_model, generator=gen), args, num_samples=3,
                   initial_params=initial)
        return mcmc.get_samples()["sigma2"]

    plain = first_draws(None)
    assert torch.equal(first_draws(defaults), plain)
    assert not torch.equal(first_draws(given), plain)


@pytest.mark.filterwarnings("ignore:num_chains=2 is more than available_cpu")
def test_initial_params_per_chain():
    args = problem(1)
    b, m, _ = args[0].shape
    gamma = torch.stack([torch.zeros(b, m, 1), torch.ones(b, m, 1)]).double()
    kernel = CollapsedGibbs(ssvs_model, generator=torch.Generator().manual_seed(0))
    seen = []

    def hook(kern, params, stage, i):
        if i == 0 and stage.startswith("Warmup"):
            seen.append(kern._initial_params["gamma"].clone())

    run(kernel, args, num_samples=2, warmup=1, num_chains=2, initial_params={"gamma": gamma},
        hook_fn=hook)
    assert len(seen) == 2
    assert torch.equal(seen[0], gamma[0]) and torch.equal(seen[1], gamma[1])


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"gamma": torch.full((2, 4, 1), 0.5)}, "must be 0 or 1"),
        ({"gamma": torch.ones(2, 4)}, r"shape \(2, 4\); the model's site has shape \(2, 4, 1\)"),
        ({"sigma2": -torch.ones(2, 1, 3)}, "sigma2'] must be positive"),
        ({"sigma2": torch.full((2, 1, 3), float("nan"))}, "contains NaN or inf"),
        ({"w": torch.zeros(2, 4, 3)}, "unknown site"),  # w is integrated out by default
        ({"beta": torch.zeros(2)}, r"unknown site\(s\) \['beta'\]"),
        ({"gamma": "abc"}, "must be a numeric tensor"),
    ],
)
def test_bad_initial_params_are_refused(params, match):
    kernel = CollapsedGibbs(ssvs_model)
    kernel.initial_params = params
    with pytest.raises(ValueError, match=match):
        kernel.setup(0, *problem())


def test_initial_weights_for_a_kernel_that_samples_them():
    args = problem()
    w = torch.full((2, 4, 3), 0.25, dtype=torch.float64)
    for kernel in (CollapsedGibbs(ssvs_model, sample_weights=True), PaperGibbs(ssvs_model)):
        kernel.initial_params = {"w": w}
        kernel.setup(0, *args)
        assert torch.equal(kernel.initial_params["w"], w)
        kernel.initial_params = None  # back to the paper's start
        kernel.setup(0, *args)
        assert float(kernel.initial_params["w"].abs().max()) == 0.0
        assert bool((kernel.initial_params["gamma"] == 1).all())


# --- chains in Pyro's worker processes --------------------------------------------------------
def _multiprocess_run(monkeypatch, context, seed=0):
    # Pyro runs chains in worker processes only where num_chains <= cpu_count - 1.
    monkeypatch.setattr(torch.multiprocessing, "cpu_count", lambda: 8)
    pyro.set_rng_seed(123)
    kernel = CollapsedGibbs(ssvs_model, generator=torch.Generator().manual_seed(seed))
    mcmc = MCMC(kernel, num_samples=40, warmup_steps=5, num_chains=2, mp_context=context,
                disable_progbar=True)
    assert type(mcmc.sampler).__name__ == "_MultiSampler"  # really the multi-process path
    mcmc.run(*problem(2))
    return mcmc.get_samples(group_by_chain=True)


def test_forked_chains_have_their_own_streams_and_are_reproducible(monkeypatch):
    a = _multiprocess_run(monkeypatch, None)  # Linux default: fork
    assert a["gamma"].shape == (2, 40, 2, 4, 1)
    assert not torch.equal(a["gamma_prob"][0], a["gamma_prob"][1])  # not one chain twice
    assert not torch.equal(a["sigma2"][0], a["sigma2"][1])
    b = _multiprocess_run(monkeypatch, None)
    for name in a:
        assert torch.equal(a[name], b[name]), name
    c = _multiprocess_run(monkeypatch, None, seed=1)
    assert not torch.equal(a["sigma2"], c["sigma2"])  # the generator's seed still counts


def test_spawned_chains_get_the_forked_chains_streams(monkeypatch):
    """Under "spawn" the kernel is pickled into each worker (its generator as plain bytes: the
    default file-descriptor sharing of torch.multiprocessing cannot rebuild a generator's
    state there); each chain's stream depends on the generator and Pyro's per-chain seed only."""
    forked = _multiprocess_run(monkeypatch, None)
    spawned = _multiprocess_run(monkeypatch, "spawn")
    for name in forked:
        assert torch.equal(forked[name], spawned[name]), name


def test_kernel_pickles_with_its_generator_state():
    import pickle

    gen = torch.Generator().manual_seed(5)
    torch.rand(3, generator=gen)  # advance it: the state, not the seed, must travel
    kernel = PaperGibbs(ssvs_model, generator=gen)
    copy = pickle.loads(pickle.dumps(kernel))
    assert torch.equal(torch.rand(4, generator=copy.generator), torch.rand(4, generator=gen))


# --- bad problems through MCMC ------------------------------------------------------------------
@pytest.mark.parametrize("kernel_cls", KERNELS)
@pytest.mark.parametrize(
    ("index", "value", "match"),
    [
        (0, float("nan"), "'phi' contains NaN or inf"),
        (0, float("inf"), "'phi' contains NaN or inf"),
        (1, float("nan"), "'w_target' contains NaN or inf"),
        (2, float("nan"), "'prior' contains NaN or inf"),
    ],
)
def test_non_finite_input_through_mcmc_is_refused(kernel_cls, index, value, match):
    args = [t.clone() for t in problem()]
    args[index].view(-1)[3] = value
    with pytest.raises(ValueError, match=match):
        run(kernel_cls(ssvs_model), args)


def test_prior_outside_unit_interval_is_refused():
    phi, y, prior = problem()
    prior = prior.clone()
    prior[0, 1] = 1.0
    with pytest.raises(ValueError, match="strictly inside"):
        run(CollapsedGibbs(ssvs_model), (phi, y, prior))


@pytest.mark.parametrize(
    "cut", [lambda p, y, q: (p[:0], y[:0], q[:0]), lambda p, y, q: (p[:, :0], y, q[:, :0]),
            lambda p, y, q: (p[..., :0], y[:, :0], q), lambda p, y, q: (p, y[..., :0], q)],
    ids=["B=0", "M=0", "N=0", "K1=0"])
def test_empty_problem_is_refused(cut):
    with pytest.raises(ValueError, match="is empty"):
        run(CollapsedGibbs(ssvs_model), cut(*problem()))


def test_bad_kernel_settings_are_refused():
    with pytest.raises(ValueError, match="init_sigma2"):
        CollapsedGibbs(ssvs_model, init_sigma2=float("inf"))
    with pytest.raises(ValueError, match="init_sigma2"):
        PaperGibbs(ssvs_model, init_sigma2=True)
    with pytest.raises(ValueError, match=r"generator must be a torch\.Generator"):
        CollapsedGibbs(ssvs_model, generator=np.random.default_rng(0))


# --- the model read from its own sites ---------------------------------------------------------
def test_hyperparameters_come_from_the_models_sites():
    def renamed(features, targets, p):  # no s_hat, other names, other hyperparameters
        return ssvs_model(features, targets, p, s_hat=0.3, slab_ratio=20.0, a=2.0, b=3.0)

    args = problem(3)
    kernel = CollapsedGibbs(renamed)
    kernel.setup(0, *args)
    h = kernel.hyper
    assert (h.s_hat, h.slab_ratio, h.a, h.b) == pytest.approx((0.3, 20.0, 2.0, 3.0), rel=1e-12)
    read = read_model(renamed, args, {})
    assert torch.equal(read.phi, args[0]) and torch.equal(read.w_target, args[1])
    basis = centred_basis(args[0].shape[-1])  # centred data: the sweeps see N − 1 coordinates
    np.testing.assert_array_equal(kernel._phi, (args[0] @ basis).numpy())
    np.testing.assert_array_equal(kernel._y, (args[1].transpose(-1, -2) @ basis).numpy())

    def draws(model, *extra):
        mcmc = run(CollapsedGibbs(model, generator=torch.Generator().manual_seed(0)),
                   (*args, *extra), num_samples=30)
        return mcmc.get_samples()["gamma_prob"]

    assert torch.equal(draws(renamed), draws(ssvs_model, 0.3, 20.0, 2.0, 3.0))
    assert not torch.equal(draws(renamed), draws(ssvs_model))


def _variant(change):
    """ssvs_model with one site changed: change(name, default distribution) → distribution."""

    def model(phi, w_target, prior):
        h = Hyperparameters()
        b, m, n = phi.shape
        k1 = w_target.shape[-1]
        shape_plate = pyro.plate("shape_params", k1, dim=-1)
        with pyro.plate("problems", b, dim=-3):
            with pyro.plate("features", m, dim=-2):
                gamma = pyro.sample("gamma", change("gamma", dist.Bernoulli(prior.unsqueeze(-1))))
                scale = (h.spike_var + (h.slab_var - h.spike_var) * gamma).sqrt()
                with shape_plate:
                    w = pyro.sample("w", change("w", dist.Normal(torch.zeros_like(scale), scale),
                                                scale=scale, gamma=gamma))
            with shape_plate:
                sigma2 = pyro.sample("sigma2", change("sigma2", dist.InverseGamma(
                    torch.tensor(5.0, dtype=phi.dtype), torch.tensor(5.0, dtype=phi.dtype))))
                with pyro.plate("demos", n, dim=-2):
                    mean = torch.einsum("...mn,...mk->...nk", phi, w)
                    pyro.sample("w_target", change("obs", dist.Normal(mean, sigma2.sqrt()),
                                                   mean=mean, sigma2=sigma2), obs=w_target)
    return model


def _keep(name, d, **_):
    return d


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda n, d, **k: dist.Laplace(d.loc, d.scale) if n == "w" else d,
         "site 'w' must be a Normal"),
        (lambda n, d, **k: dist.Gamma(d.concentration, d.rate) if n == "sigma2" else d,
         "site 'sigma2' must be a InverseGamma"),
        (lambda n, d, **k: dist.StudentT(4.0, d.loc, d.scale) if n == "obs" else d,
         "site 'w_target' must be a Normal"),
        (lambda n, d, **k: dist.Normal(d.loc, d.scale * (1 + torch.arange(
            d.scale.shape[-2], dtype=d.scale.dtype)[:, None])) if n == "w" else d,
         "one standard deviation for every weight"),
        (lambda n, d, **k: dist.Normal(d.loc + 1.0, d.scale) if n == "w" else d,
         "must have mean 0"),
        (lambda n, d, **k: dist.Normal(k["mean"] + 0.5, d.scale) if n == "obs" else d,
         "no offset"),
        (lambda n, d, **k: dist.Normal(k["mean"] ** 3, d.scale) if n == "obs" else d,
         "linear in w"),
        (lambda n, d, **k: dist.Normal(k["mean"].detach(), d.scale) if n == "obs" else d,
         "differentiable torch function"),
        (lambda n, d, **k: dist.Normal(d.loc, k["sigma2"]) if n == "obs" else d,
         "standard deviation σ_k"),
        (lambda n, d, **k: dist.Normal(d.loc, 1.06 - 0.9 * k["gamma"]) if n == "w" else d,
         "broader under γ = 1"),
        (lambda n, d, **k: d.mask(False) if n == "w" else d, "site 'w' must be a Normal "
         "distribution .*got MaskedDistribution"),
    ],
)
def test_models_outside_the_kernels_family_are_refused(change, match):
    args = problem(4)
    CollapsedGibbs(_variant(_keep)).setup(0, *args)  # the unchanged variant is accepted
    with pytest.raises(ValueError, match=match):
        CollapsedGibbs(_variant(change)).setup(0, *args)


def test_extra_latent_site_is_refused():
    def model(phi, w_target, prior):
        pyro.sample("tau", dist.HalfNormal(1.0))
        return ssvs_model(phi, w_target, prior)

    with pytest.raises(ValueError, match=r"latent sample site\(s\) \['tau'\]"):
        PaperGibbs(model).setup(0, *problem())


def test_reading_the_model_draws_no_random_number():
    torch.manual_seed(7)
    expected = torch.rand(2)
    torch.manual_seed(7)
    CollapsedGibbs(ssvs_model).setup(0, *problem())
    assert torch.equal(torch.rand(2), expected)


# --- σ²'s degrees of freedom -------------------------------------------------------------------
def _reference_sigma2_mean(phi_n, y, prior, dof_drop):
    """E[σ_k² | W̃] by brute force (every γ, scipy quad over σ²), the likelihood in N dims
    (dof_drop = 0) or on the N − 1 contrasts orthogonal to the constant direction (dof_drop = 1)."""
    h = Hyperparameters()
    m, n = phi_n.shape
    basis = np.linalg.qr(np.c_[np.ones(n), np.eye(n)[:, : n - 1]])[0][:, dof_drop:]
    post, means = [], []
    for gamma in itertools.product([0, 1], repeat=m):
        g = np.array(gamma, dtype=float)
        var = np.where(g > 0.5, h.slab_var, h.spike_var)
        a_mat = basis.T @ phi_n.T @ (var[:, None] * phi_n) @ basis
        log_lik, mean_k = 0.0, []
        for k in range(y.shape[1]):
            yk = basis.T @ y[:, k]

            def dens(s2, power, yk=yk, a_mat=a_mat):
                cov = s2 * np.eye(len(yk)) + a_mat
                return s2**power * np.exp(multivariate_normal.logpdf(yk, cov=cov)
                                          + invgamma.logpdf(s2, h.a, scale=h.b))

            z0 = quad(dens, 0, np.inf, args=(0,), limit=200)[0]
            mean_k.append(quad(dens, 0, np.inf, args=(1,), limit=200)[0] / z0)
            log_lik += np.log(z0)
        post.append(log_lik + np.sum(g * np.log(prior) + (1 - g) * np.log1p(-prior)))
        means.append(mean_k)
    w = np.exp(np.array(post) - max(post))
    return (w / w.sum()) @ np.array(means)


def test_sigma2_counts_n_degrees_of_freedom_in_enumeration_and_both_samplers():
    rng = np.random.default_rng(11)
    m, n, k1 = 3, 4, 2
    phi = rng.normal(size=(m, n))
    y = phi.T @ np.array([[1.0, -0.5], [0.0, 0.0], [0.0, 0.0]]) + 0.5 * rng.normal(size=(n, k1))
    prior = np.array([0.3, 0.5, 0.4])
    p = standardise(phi, y, prior, scaling="column")
    phi_n, y_n = p.phi[0].numpy(), p.w_target[0].numpy()
    ref_n = _reference_sigma2_mean(phi_n, y_n, prior, 0)
    ref_n1 = _reference_sigma2_mean(phi_n, y_n, prior, 1)
    exact = exact_sigma2_mean(phi, y, prior, scaling="column")
    np.testing.assert_allclose(exact, ref_n, rtol=1e-6)
    tol = 0.02  # a few Monte Carlo standard errors at 32 × 1500 draws
    assert np.abs(ref_n1 / ref_n - 1).min() > 3 * tol  # the test can tell N from N − 1
    # the γ posterior does not depend on the choice (the dropped direction is γ-free) ...
    reps = 32
    args = (p.phi.repeat(reps, 1, 1), p.w_target.repeat(reps, 1, 1), p.prior.repeat(reps, 1))
    for kernel in (CollapsedGibbs(ssvs_model, generator=torch.Generator().manual_seed(0)),
                   CollapsedGibbs(ssvs_model, generator=torch.Generator().manual_seed(1),
                                  sample_weights=True),
                   PaperGibbs(ssvs_model, generator=torch.Generator().manual_seed(2))):
        s = run(kernel, args, num_samples=1500, warmup=100).get_samples()
        got = s["sigma2"].mean((0, 1))[0].numpy()
        # ... but σ²'s does: every sampler agrees with the N-dof enumeration
        np.testing.assert_allclose(got, exact, rtol=tol, err_msg=type(kernel).__name__)
    incl = exact_inclusion_probs(phi, y, prior, scaling="column")
    assert incl.shape == (m,) and incl[0] > 0.5


# --- select_features / FeatureSelection ---------------------------------------------------------
def _small_selection():
    rng = np.random.default_rng(0)
    phi, y = rng.normal(size=(5, 6)), rng.normal(size=(6, 3))
    return select_features(phi, y, np.full(5, 0.3), num_samples=np.int64(50),
                           warmup=np.int32(5), num_chains=np.int64(2), seed=np.int64(3)), phi


def test_numpy_integers_are_accepted_as_counts():
    res, _ = _small_selection()
    assert res.num_samples == 50 and type(res.num_samples) is int
    assert res.num_chains == 2 and res.warmup == 5 and res.seed == 3


@pytest.mark.parametrize(("seed", "match"), [(None, "seed must be an integer"),
                                             (1.5, "seed must be an integer"),
                                             (True, "seed must be an integer")])
def test_bad_seed_is_refused(seed, match):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=match):
        select_features(rng.normal(size=(3, 4)), rng.normal(size=(4, 2)), np.full(3, 0.3),
                        num_samples=5, warmup=0, seed=seed)


def test_predict_checks_its_features():
    res, phi = _small_selection()
    assert res.predict(phi.T).shape == (6, 3)
    with pytest.raises(ValueError, match=r"M = 5 features, got shape \(6, 4\)"):
        res.predict(phi.T[:, :4])
    bad = phi.T.copy()
    bad[0, int(np.flatnonzero(~res.selected.numpy())[0]) if (~res.selected).any() else 0] = np.nan
    with pytest.raises(ValueError, match="phi contains NaN or inf"):
        res.predict(bad)


def test_hyperparameters_take_numpy_scalars_but_not_bools():
    h = Hyperparameters(np.float32(0.15), np.int64(50), np.float64(5), 5)
    assert h.slab_var == pytest.approx(50 * 0.15**2, rel=1e-6)
    with pytest.raises(ValueError, match="s_hat must be a positive finite number"):
        Hyperparameters(True)


def test_exact_enumeration_checks_grid_size():
    rng = np.random.default_rng(0)
    args = rng.normal(size=(3, 4)), rng.normal(size=(4, 2)), np.full(3, 0.3)
    with pytest.raises(ValueError, match="grid_size must be an integer >= 3"):
        exact_inclusion_probs(*args, grid_size=80.5)
    with pytest.raises(ValueError, match="grid_size must be an integer >= 3"):
        exact_sigma2_mean(*args, grid_size=2)
    assert exact_inclusion_probs(*args, grid_size=np.int64(201)).shape == (3,)


def test_logging_and_diagnostics_before_setup():
    kernel = CollapsedGibbs(ssvs_model)
    assert kernel.logging() == {"flips/sweep": "0.00"}
    assert kernel.diagnostics() == {"flip_rate": 0.0, "sweeps": 0}


@pytest.mark.parametrize("hyper", [Hyperparameters(), Hyperparameters(0.1, 37.3, 2.5, 0.7),
                                   Hyperparameters(0.33, 7.0, 5.0, 5.0)])
def test_problem_without_tracing_is_what_the_kernel_reads_from_the_model(hyper):
    """select_features sets its kernel up from ssvs_problem (no tracing); MCMC from read_model:
    the two must agree bit for bit, hyperparameters included, or their chains would differ."""

    phi, y, prior = problem(3, b=3, m=5, n=6, k1=4)
    read = read_model(ssvs_model, (phi, y, prior, hyper.s_hat, hyper.slab_ratio, hyper.a,
                                   hyper.b), {})
    direct = ssvs_problem(phi, y, prior, hyper)
    for name in ("phi", "w_target", "prior"):
        assert torch.equal(getattr(read, name), getattr(direct, name)), name
    assert read.hyper == direct.hyper and read.shape == direct.shape
    assert read.obs_name == direct.obs_name
    other = ssvs_problem(phi, y, prior, Hyperparameters(hyper.s_hat * 1.01, hyper.slab_ratio,
                                                        hyper.a, hyper.b))
    assert other.hyper != read.hyper  # the comparison can fail

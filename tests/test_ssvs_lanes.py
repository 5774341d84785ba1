"""The lane sweep (skillprior.ssvs.sweeps_simd): its conditionals against the per-problem kernel's
dense algebra, its draws independent of how problems are blocked and threaded, its N = 4 loops
bit-equal to the generic ones, and SIMD code where the CPU has it. Exactness against enumeration
is in tests/test_ssvs.py (both sweeps)."""

import platform
import re

import numba
import numpy as np
import pytest
import torch
from test_ssvs import sigma2_conditional_mean

from skillprior.ssvs import CollapsedGibbs, Hyperparameters, ssvs_model, sweeps, sweeps_simd

HYPER = Hyperparameters()


def _batch(b, m=9, n=4, k1=5, seed=0):
    rng = np.random.default_rng(seed)
    phi = rng.normal(size=(b, m, n))
    w = np.zeros((b, m, k1))
    w[:, :2] = rng.normal(size=(b, 2, k1)) * 2
    y = np.einsum("bmn,bmk->bkn", phi, w) + 0.3 * rng.normal(size=(b, k1, n))
    logit = rng.normal(size=(b, m))
    return phi, y, logit


def _run(phi, y, logit, sweeps=40, warmup=5, **kw):
    b, m, _ = phi.shape
    k1 = y.shape[1]
    out = {"gamma": np.ones((b, m)), "sigma2": np.ones((b, k1)), "prob": np.zeros((b, m)),
           "gamma_sum": np.zeros((b, m)), "prob_sum": np.zeros((b, m)),
           "flips": np.zeros(b, np.int64)}
    keys = np.random.default_rng(11).integers(0, 2**62, sweeps)
    sweeps_simd.lanes_run(phi, y, logit, out["gamma"], out["sigma2"], HYPER.spike_var,
                     HYPER.slab_var, HYPER.a + 2.5, HYPER.b, keys, warmup, out["prob"],
                     out["gamma_sum"], out["prob_sum"], out["flips"], **kw)
    return out


@pytest.mark.parametrize("n", [4, 6])  # the N = 4 loops and the generic ones
def test_lane_conditionals_equal_the_per_problem_kernels(n):
    phi, y, logit = _batch(3, n=n)
    rng = np.random.default_rng(1)
    for b in range(3):
        gamma = (rng.random(phi.shape[1]) < 0.4).astype(float)
        sigma2 = rng.uniform(0.05, 3.0, y.shape[1])
        for j in range(phi.shape[1]):
            want = sweeps.collapsed_log_odds(phi[b], y[b], gamma, sigma2, logit[b],
                                              HYPER.spike_var, HYPER.slab_var, j)
            got = sweeps_simd.lanes_log_odds(phi[b], y[b], gamma, sigma2, logit[b],
                                        HYPER.spike_var, HYPER.slab_var, j)
            assert abs(got - want) <= 1e-9 * max(1.0, abs(want)), (b, j, got, want)


@pytest.mark.parametrize("n", [4, 6])
def test_draws_do_not_depend_on_blocks_or_threads(n):
    """70 problems in blocks of 32 across threads, of 7 serially, one at a time, and the first
    35 as a batch of their own: the same draws, bit for bit (each problem's stream is keyed by
    its index and its lanes never mix with another's)."""
    phi, y, logit = _batch(70, n=n)
    ref = _run(phi, y, logit, parallel=True)
    assert ref["flips"].sum() > 0 and ref["gamma_sum"].sum() > 0  # γ moved, sums were taken
    for kw in ({"lanes": 7, "parallel": False}, {"lanes": 1, "parallel": False},
               {"lanes": 64, "parallel": True}):
        other = _run(phi, y, logit, **kw)
        for name, value in ref.items():
            np.testing.assert_array_equal(other[name], value, err_msg=f"{name} {kw}")
    head = _run(phi[:35], y[:35], logit[:35])
    np.testing.assert_array_equal(head["gamma"], ref["gamma"][:35])
    np.testing.assert_array_equal(head["sigma2"], ref["sigma2"][:35])
    assert sweeps_simd.block_width(70) == 24 and sweeps_simd.block_width(540) == 32
    assert sweeps_simd.block_width(1) == 1 and sweeps_simd.block_width(5, lanes=2) == 2
    with pytest.raises(ValueError, match="lanes"):
        sweeps_simd.block_width(10, lanes=0)


def test_n4_loops_give_the_generic_loops_bits():
    rng = np.random.default_rng(3)
    n, nl, k1 = 4, 9, 5
    kn = nl * k1
    c = rng.normal(size=(n * (n + 1) // 2, kn))
    phk, ytk = rng.normal(size=(n, kn)), rng.normal(size=(n, kn))
    outs = []
    for fn in (sweeps_simd._lane_quadratics, sweeps_simd._lane_quadratics4):
        u, q, rr = np.empty((n, kn)), np.empty(kn), np.empty(kn)
        fn(c, phk, ytk, u, q, rr)
        outs.append((u, q, rr))
    for a, b in zip(*outs, strict=True):
        np.testing.assert_array_equal(a, b)
    u = outs[0][0]
    coef_l = np.where(rng.random(nl) < 0.5, 1.1, 0.0)
    dd = rng.uniform(0.5, 2.0, kn)
    down = []
    for fn in (sweeps_simd._lane_downdate, sweeps_simd._lane_downdate4):
        cc = c.copy()
        fn(cc, u, coef_l, dd, np.empty((n, kn)))
        down.append(cc)
    np.testing.assert_array_equal(down[0], down[1])
    ph = rng.normal(size=(7, n, nl))
    gam = (rng.random((7, nl)) < 0.5).astype(float)
    gram0 = np.ascontiguousarray(np.einsum("jrl,jcl->rcl", ph, ph))
    grams = []
    for fn in (sweeps_simd._lane_gram, sweeps_simd._lane_gram4):
        a = np.empty((n, n, nl))
        fn(ph, gram0, gam, HYPER.spike_var, HYPER.slab_var - HYPER.spike_var, a)
        grams.append(a)
    np.testing.assert_array_equal(grams[0], grams[1])
    want = np.einsum("jrl,jl,jcl->rcl", ph, HYPER.spike_var + (HYPER.slab_var - HYPER.spike_var)
                     * gam, ph)
    np.testing.assert_allclose(grams[0], want, rtol=1e-12, atol=1e-12)
    kept = np.tile(coef_l == 0.0, k1)  # lanes that did not flip keep C⁻¹ exactly
    np.testing.assert_array_equal(down[0][:, kept], c[:, kept])
    assert not np.array_equal(down[0][:, ~kept], c[:, ~kept])


def test_inverses_are_inverses():
    rng = np.random.default_rng(4)
    n, nl, k1 = 5, 3, 2
    x = rng.normal(size=(nl, n, 8))
    a = np.ascontiguousarray(np.einsum("lik,ljk->ijl", x, x))
    s2 = rng.uniform(0.1, 2.0, k1 * nl)
    cinv = np.empty((n * (n + 1) // 2, k1 * nl))
    sweeps_simd._lane_inverses(a, s2, cinv, np.zeros((n, n, k1 * nl)), np.empty((n, k1 * nl)),
                          np.empty(k1 * nl))
    iu = np.triu_indices(n)
    for k in range(k1):
        for lane in range(nl):
            want = np.linalg.inv(a[:, :, lane] + s2[k * nl + lane] * np.eye(n))
            np.testing.assert_allclose(cinv[:, k * nl + lane], want[iu], rtol=1e-10, atol=1e-12)


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="x86 mnemonics")
def test_the_lane_loops_compile_to_packed_double_arithmetic():
    """SSE2 and later: packed float64 multiplies (mulpd on xmm/ymm/zmm) in the hot loops.
    (Recompiled here without the on-disk cache, whose code numba cannot show.)"""
    n, nl, k1 = 4, 32, 5
    kn = nl * k1
    vec, mat = np.zeros(kn), np.zeros((n, kn))
    cases = {"_lane_quadratics4": (np.zeros((10, kn)), mat, mat, mat, vec, vec),
             "_lane_downdate4": (np.zeros((10, kn)), mat, np.zeros(nl), vec, mat.copy()),
             "_lane_inverses": (np.zeros((n, n, nl)), vec + 1.0, np.zeros((10, kn)),
                                np.zeros((n, n, kn)), mat, vec)}
    for name, args in cases.items():
        fn = numba.njit(error_model="numpy")(getattr(sweeps_simd, name).py_func)
        fn(*args)
        asm = "\n".join(fn.inspect_asm(sig) for sig in fn.signatures)
        assert re.search(r"\bv?mulpd\s", asm), name


def test_sweep_option_is_checked():
    with pytest.raises(ValueError, match="sweep must be one of"):
        CollapsedGibbs(ssvs_model, sweep="fast")
    with pytest.raises(ValueError, match="sample_weights=True needs sweep='per_problem'"):
        CollapsedGibbs(ssvs_model, sample_weights=True, sweep="lanes")
    assert CollapsedGibbs(ssvs_model).sweep == "lanes"
    assert CollapsedGibbs(ssvs_model, sample_weights=True).sweep == "per_problem"


def test_both_sweeps_draw_the_same_first_gamma_updates():
    """Same conditionals, same uniforms: the two sweeps' first sweep of γ updates agrees (p(γ_j =
    1 | ·) to round-off, the decisions exactly here). Their σ² steps draw the noise differently
    (C⁻¹ and Cholesky of I − σ²C⁻¹ here, a pivoted factor of A there), so the chains then part."""
    from skillprior.ssvs.gibbs import ssvs_problem
    from skillprior.ssvs.preprocess import standardise

    phi, y, _ = _batch(20, n=5)
    prior = np.random.default_rng(5).uniform(0.1, 0.5, (20, 9))
    p = standardise(phi.transpose(0, 1, 2), y.transpose(0, 2, 1), prior)
    sums = {}
    for sweep in ("lanes", "per_problem"):
        kernel = CollapsedGibbs(ssvs_model, generator=torch.Generator().manual_seed(3),
                                sweep=sweep)
        sums[sweep] = kernel.run_problem_sweeps(ssvs_problem(p.phi, p.w_target, p.prior, HYPER),
                                                0, 1)
    torch.testing.assert_close(sums["lanes"].prob_sum, sums["per_problem"].prob_sum,
                               rtol=1e-9, atol=1e-12)
    assert torch.equal(sums["lanes"].gamma_sum, sums["per_problem"].gamma_sum)


@pytest.mark.parametrize("singular", [False, True])
def test_lane_sigma2_step_has_the_exact_conditional_mean(singular):
    """σ_k² | γ, σ², w̃ by the lane sweep's step (ε_k through C_k⁻¹ and the Cholesky factor of
    I − σ_k² C_k⁻¹) against the closed form, as tests/test_ssvs.py checks the per-problem step:
    ε_k ~ N(σ² C⁻¹ w̃_k, σ² I − σ⁴ C⁻¹), E[σ_k²'] = (b + ½ E‖ε_k‖²) / (a + N/2 − 1). A singular
    A (one feature, N = 4 > 1) takes the pivoted fallback, with the same mean."""
    rng = np.random.default_rng(14)
    n, k1 = 4, 5
    f = rng.normal(size=(1 if singular else 6, n))
    yt = rng.normal(size=(k1, n))
    gamma = np.array([1.0] if singular else [1.0, 0, 1, 0, 0, 0])
    sigma2 = np.array([0.4, 0.9, 1.6, 0.7, 2.5])
    expected = sigma2_conditional_mean(f, yt, gamma, sigma2, HYPER)  # this module's
    count = 40000
    draws, fallbacks = sweeps_simd.lanes_sigma2_draws(f, yt, gamma, sigma2, HYPER.a + n / 2,
                                                      HYPER.b, HYPER.spike_var, HYPER.slab_var,
                                                      12345, count)
    assert fallbacks == (count if singular else 0)
    se = draws.std(0) / np.sqrt(count)
    assert np.all(np.abs(draws.mean(0) - expected) < 4 * se), (draws.mean(0), expected, se)
    assert np.all(np.abs(HYPER.b / (HYPER.a + n / 2 - 1) - expected) > 10 * se)  # sabotage


def test_ziggurat_normals_are_standard_normal():
    """1e6 draws of the σ² step's normals: moments, the tail beyond the ziggurat's base strip
    (R ≈ 3.44, drawn by the separate tail method) and Kolmogorov-Smirnov, at fixed seeds."""
    from scipy import stats

    count = 1_000_000
    x = sweeps_simd.zig_normals(2024, count)
    assert np.array_equal(x, sweeps_simd.zig_normals(2024, count))  # the key decides the stream
    se = 1 / np.sqrt(count)
    assert abs(x.mean()) < 5 * se and abs(x.var() - 1) < 5 * np.sqrt(2) * se
    assert abs(stats.skew(x)) < 5 * np.sqrt(6) * se
    assert abs(stats.kurtosis(x)) < 5 * np.sqrt(24) * se
    tail = 2 * stats.norm.sf(sweeps_simd._ZIG_R)
    assert abs((np.abs(x) > sweeps_simd._ZIG_R).mean() - tail) < 5 * np.sqrt(tail / count)
    assert stats.kstest(x, "norm").pvalue > 1e-3
    assert stats.kstest(0.97 * x, "norm").pvalue < 1e-6  # the test can tell a 3 % scale error


def test_rows_of_zeros_skip_their_algebra_with_the_same_bits():
    """Padded (all-zero) rows of Φ: a block where every lane has them skips their quadratics and
    downdates; the same problems in blocks where another lane's row is not zero compute them.
    The padded problems' draws are the same, bit for bit, and their padded γ follow the prior."""
    phi, y, logit = _batch(64, n=4)
    phi[:32, 6:] = 0.0  # problems 0..31 have M = 6, padded to 9
    alone = _run(phi[:32], y[:32], logit[:32], sweeps=200, lanes=32)  # one block: all blank
    mixed = _run(phi, y, logit, sweeps=200, lanes=64)  # one block with problems 32..63
    for name in alone:
        np.testing.assert_array_equal(alone[name], mixed[name][:32], err_msg=name)
    prior = 1 / (1 + np.exp(-logit[:32, 6:]))
    np.testing.assert_allclose(alone["prob"][:, 6:], prior, rtol=1e-15)

"""Compiled Gibbs sweeps for batches of independent SSVS problems (numba, float64).

Per batch element b (B problems in all): phi (M, N) normalised features, y (K1, N) = w̃ᵀ normalised
targets, gamma (M,) in {0, 1}, sigma2 (K1,), logit_prior (M,) = log p(γ_j=1) − log p(γ_j=0).
Everything is written as explicit loops over these tiny arrays: at N ≈ 5 a BLAS or LAPACK call
costs more than the arithmetic it does. (For centred data the kernels pass N − 1 projected
coordinates here, and the σ² conditional's shape a_post = a + N/2 with the full N: gibbs.py.)

The collapsed sweep works with the marginal covariances C_k = σ_k² I + A, A = Φᵀ D_γ Φ (N×N, D_γ
the weights' prior variances), through their Cholesky factors C_k = L_k L_kᵀ: the conditional of
γ_j needs q_k = φ_jᵀ C_k⁻¹ φ_j = ‖L_k⁻¹ φ_j‖² and r_k = w̃_kᵀ C_k⁻¹ φ_j = (L_k⁻¹ w̃_k)ᵀ(L_k⁻¹ φ_j),
one triangular solve per k. A flip of γ_j moves A by δ φ_j φ_jᵀ, and the K1 factors are
recomputed from A (N³/6 each: no drift, no downdating). σ² is refreshed through the noise
ε_k = w̃_k − Φᵀ w_k with w integrated out: with A = F Fᵀ (pivoted Cholesky, rank r ≤ N) and
M_k = σ_k² I + FᵀF (r×r), Woodbury gives ε_k | γ, σ², w̃ ~ N(w̃_k − F M_k⁻¹ Fᵀ w̃_k, σ_k² F M_k⁻¹ Fᵀ),
then σ_k² | ε_k ~ Inv-Gamma(a + N/2, b + ½‖ε_k‖²).

The collapsed kernel's default sweep is :mod:`skillprior.ssvs.sweeps_simd` (problems in SIMD
blocks, Sherman-Morrison on C_k⁻¹); :func:`collapsed_run` here is its ``sweep="per_problem"``
option (and its only sweep with ``sample_weights=True``). The σ² step below serves both.

Runs: :func:`collapsed_run` and :func:`paper_run` take S sweep keys and advance every problem
through S sweeps in one call (one parallel region for the whole run, problems split across the
threads), summing γ and p(γ_j = 1 | ·) over the sweeps after the warm-up. The Pyro kernels call
them with S = 1 per ``sample``; ``select_features`` with S = warmup + samples: the same compiled
code, so the same draws.

Random numbers: each sweep has one 64-bit key (drawn by the caller from its seeded
``torch.Generator``); problem b hashes (key, b) into a splitmix64 stream. The result is the same
whatever the number of threads and whichever thread runs which problem.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

PARALLEL_MIN_WORK = 64
"""Runs of fewer problem-sweeps than this (B · S), or of one problem, stay on one thread: a
parallel region costs more than it saves there, and far more when the other cores are busy."""

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_PIVOT_RTOL = 1e-12
"""Pivoted Cholesky of A stops at pivots below this fraction of A's largest diagonal entry (A is
singular after centring: its null direction is round-off, not variance)."""


# --- random numbers ---------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _next_u64(state):
    state[0] += _GOLDEN
    z = state[0]
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always")
def _uniform(state):
    """Uniform on [0, 1) with 53 random bits."""
    return float(_next_u64(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def _seed(state, key, index):
    """state (1,) uint64 ← the random stream of problem ``index`` in the sweep keyed ``key``."""
    state[0] = np.uint64(key) ^ (np.uint64(index) * _MIX2)
    _next_u64(state)


@njit(cache=True)
def _fill_normal(state, out, count):
    """``count`` standard normals into out[:count] (Marsaglia's polar method, both outputs)."""
    i = 0
    while i < count:
        u = 2.0 * _uniform(state) - 1.0
        v = 2.0 * _uniform(state) - 1.0
        r2 = u * u + v * v
        if r2 >= 1.0 or r2 == 0.0:
            continue
        f = math.sqrt(-2.0 * math.log(r2) / r2)
        out[i] = u * f
        if i + 1 < count:
            out[i + 1] = v * f
        i += 2


@njit(cache=True)
def _one_normal(state):
    while True:
        u = 2.0 * _uniform(state) - 1.0
        v = 2.0 * _uniform(state) - 1.0
        r2 = u * u + v * v
        if 0.0 < r2 < 1.0:
            return u * math.sqrt(-2.0 * math.log(r2) / r2)


@njit(cache=True, inline="always")
def _marsaglia_tsang(state, alpha, normal):
    """Gamma(alpha, 1) for alpha >= 1 (Marsaglia & Tsang, 2000, with their squeeze), its
    normals from the jitted ``normal(state)``. Inlined where it is called, so ``normal`` is
    the caller's global, resolved when compiling (passed as a value, it would make every
    caller uncacheable: numba's "dynamic globals")."""
    d = alpha - 1.0 / 3.0
    c = 1.0 / math.sqrt(9.0 * d)
    while True:
        x = normal(state)
        v = 1.0 + c * x
        if v <= 0.0:
            continue
        v = v * v * v
        u = 1.0 - _uniform(state)
        x2 = x * x
        if u < 1.0 - 0.0331 * x2 * x2:
            return d * v
        if math.log(u) < 0.5 * x2 + d - d * v + d * math.log(v):
            return d * v


@njit(cache=True)
def _standard_gamma(state, alpha):
    """Gamma(alpha, 1) for alpha >= 1, from Marsaglia's polar normals."""
    return _marsaglia_tsang(state, alpha, _one_normal)


@njit(cache=True)
def _inv_gamma(state, alpha, beta):
    """Inv-Gamma(alpha, beta) for alpha >= 1."""
    return beta / _standard_gamma(state, alpha)


@njit(cache=True, inline="always")
def _sigmoid(x):
    if x >= 0.0:
        return 1.0 / (1.0 + math.exp(-x))
    e = math.exp(x)
    return e / (1.0 + e)


@njit(cache=True)
def prior_variances(gamma, spike, slab):
    """(M,) prior variance of each feature's weights: š² where γ_j = 1, ŝ² where γ_j = 0."""
    var = np.empty(gamma.shape[0])
    _set_variances(gamma, spike, slab, var)
    return var


@njit(cache=True)
def _set_variances(gamma, spike, slab, var):
    for j in range(gamma.shape[0]):
        var[j] = slab if gamma[j] > 0.5 else spike


# --- small dense linear algebra ---------------------------------------------------------------
@njit(cache=True)
def _gram(phi, var, a):
    """a (N, N) ← Φᵀ diag(var) Φ."""
    m, n = phi.shape
    for r in range(n):
        for c in range(n):
            a[r, c] = 0.0
    for j in range(m):
        vj = var[j]
        for r in range(n):
            pr = vj * phi[j, r]
            for c in range(r, n):
                a[r, c] += pr * phi[j, c]
    for r in range(n):
        for c in range(r):
            a[r, c] = a[c, r]


@njit(cache=True)
def _cholesky(c, l):
    """l (N, N) ← lower Cholesky factor of the positive definite c (N, N)."""
    n = c.shape[0]
    for i in range(n):
        for j in range(i + 1):
            acc = c[i, j]
            for k in range(j):
                acc -= l[i, k] * l[j, k]
            if i == j:
                l[i, i] = math.sqrt(acc)
            else:
                l[i, j] = acc / l[j, j]
        for j in range(i + 1, n):
            l[i, j] = 0.0


@njit(cache=True)
def _cho_solve(l, x):
    """x ← (l lᵀ)⁻¹ x in place."""
    n = l.shape[0]
    for i in range(n):
        acc = x[i]
        for k in range(i):
            acc -= l[i, k] * x[k]
        x[i] = acc / l[i, i]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, n):
            acc -= l[k, i] * x[k]
        x[i] = acc / l[i, i]


@njit(cache=True)
def psd_factor(a, f, work):
    """A = F Fᵀ for the positive semidefinite a (N, N) by Cholesky with diagonal pivoting.

    f (N, N) ← F in its first r columns (the rest zero), rows in a's order; returns the rank r:
    pivots below ``_PIVOT_RTOL`` · max diag(a) end the factorisation. work (N, N) is scratch.
    """
    n = a.shape[0]
    top = 0.0
    for i in range(n):
        for c in range(n):
            work[i, c] = a[i, c]
            f[i, c] = 0.0
        top = max(top, a[i, i])
    tol = _PIVOT_RTOL * top
    rank = 0
    for _ in range(n):
        p = -1
        best = tol
        for i in range(n):
            if work[i, i] > best:
                best = work[i, i]
                p = i
        if p < 0:
            break
        s = 1.0 / math.sqrt(best)
        for i in range(n):
            f[i, rank] = work[i, p] * s
        for i in range(n):
            fi = f[i, rank]
            for c in range(n):
                work[i, c] -= fi * f[c, rank]
        work[p, p] = 0.0  # exactly: p is done
        rank += 1
    return rank


# --- the collapsed kernel's conditionals -------------------------------------------------------
# Layout: the K1 factors are interleaved, k fastest: chol (N, N, K1), dinv/zs/x (N, K1), so that
# the K1 triangular solves run side by side (independent chains, not one long dependency chain).
@njit(cache=True)
def shifted_factors(a, rows, rhs, shift, chol, dinv, sol):
    """For every k: L_k = Cholesky factor of a[:rows, :rows] + shift_k I, and sol[:, k] ← L_k⁻¹
    rhs[:, k]. a (N, N); rhs, sol (N, K1); shift (K1,); chol (N, N, K1) (lower triangles
    written), dinv (N, K1) ← 1 / diag(L_k)."""
    k1 = shift.shape[0]
    for i in range(rows):
        for jj in range(i + 1):
            aij = a[i, jj]
            for k in range(k1):
                acc = aij
                for c in range(jj):
                    acc -= chol[i, c, k] * chol[jj, c, k]
                if i == jj:
                    d = math.sqrt(acc + shift[k])
                    chol[i, i, k] = d
                    dinv[i, k] = 1.0 / d
                else:
                    chol[i, jj, k] = acc * dinv[jj, k]
        for k in range(k1):
            acc = rhs[i, k]
            for c in range(i):
                acc -= chol[i, c, k] * sol[c, k]
            sol[i, k] = acc * dinv[i, k]


@njit(cache=True)
def flip_log_lik_ratio(phi_j, chol, dinv, zs, delta, x, q, r):
    """log p(w̃ | γ with feature j's prior variance moved by ``delta``) − log p(w̃ | γ).

    phi_j (N,); chol (N, N, K1), dinv (N, K1): the Cholesky factors L_k of C_k = σ_k² I + A (see
    :func:`shifted_factors`); zs (N, K1) = L_k⁻¹ w̃_k; x (N, K1), q, r (K1,) scratch. With
    q_k = ‖L_k⁻¹ φ_j‖² and r_k = zs_k · L_k⁻¹ φ_j, the matrix determinant lemma and
    Sherman-Morrison on C_k + δ φ_j φ_jᵀ give −½ Σ_k [log(1 + δ q_k) − δ r_k² / (1 + δ q_k)].
    """
    n, k1 = zs.shape
    for k in range(k1):
        q[k] = 0.0
        r[k] = 0.0
    for i in range(n):
        p = phi_j[i]
        for k in range(k1):
            acc = p
            for c in range(i):
                acc -= chol[i, c, k] * x[c, k]
            xi = acc * dinv[i, k]
            x[i, k] = xi
            q[k] += xi * xi
            r[k] += zs[i, k] * xi
    det = 1.0
    quad = 0.0
    for k in range(k1):
        d = 1.0 + delta * q[k]
        det *= d
        quad += r[k] * r[k] / d
    return -0.5 * (math.log(det) - delta * quad)


@njit(cache=True)
def _draw_sigma2_collapsed(state, yt, a, sigma2, a_post, b_rate, f, g, work, ft_y, h, chol,
                           dinv, z, rss):
    """σ_k² | γ, w̃ (w integrated out) for every k, through the noise ε_k (module docstring);
    a_post = a + N/2 with N the number of demos (before any projection: see gibbs.py).

    yt (N, K1) = W̃, a (N, N) = A; f, g, work (N, N), ft_y, h (N, K1), chol (N, N, K1),
    dinv (N, K1), z (N·K1,) and rss (K1,) are scratch.
    """
    n, k1 = yt.shape
    rank = psd_factor(a, f, work)
    for r in range(rank):  # g ← FᵀF, ft_y ← Fᵀ w̃
        for c in range(r, rank):
            acc = 0.0
            for i in range(n):
                acc += f[i, r] * f[i, c]
            g[r, c] = acc
            g[c, r] = acc
        for k in range(k1):
            ft_y[r, k] = 0.0
        for i in range(n):
            fir = f[i, r]
            for k in range(k1):
                ft_y[r, k] += fir * yt[i, k]
    _fill_normal(state, z, rank * k1)
    shifted_factors(g, rank, ft_y, sigma2, chol, dinv, h)  # h ← R_k⁻¹ Fᵀ w̃_k
    for i in range(rank):  # h ← R_k⁻ᵀ (h − σ_k ξ)
        for k in range(k1):
            h[i, k] -= math.sqrt(sigma2[k]) * z[i * k1 + k]
    for i in range(rank - 1, -1, -1):
        for k in range(k1):
            acc = h[i, k]
            for c in range(i + 1, rank):
                acc -= chol[c, i, k] * h[c, k]
            h[i, k] = acc * dinv[i, k]
    for k in range(k1):
        rss[k] = 0.0
    for i in range(n):  # ε = w̃_k − F h
        for k in range(k1):
            e = yt[i, k]
            for r in range(rank):
                e -= f[i, r] * h[r, k]
            rss[k] += e * e
    for k in range(k1):
        sigma2[k] = _inv_gamma(state, a_post, b_rate + 0.5 * rss[k])


@njit(cache=True)
def _draw_weights(phi, y, var, a, sigma2, z, w, c_mat, l, resid):
    """w_k ~ N(D Φ C_k⁻¹ w̃_k, D − D Φ C_k⁻¹ Φᵀ D) for every k, by Matheron's rule.

    a = Φᵀ D Φ (N, N); z: (M + N) · K1 standard normals; w (M, K1) ← the draw;
    c_mat, l (N, N) and resid (N,) are scratch.
    """
    m, n = phi.shape
    k1 = y.shape[0]
    for k in range(k1):
        for r in range(n):
            for c in range(n):
                c_mat[r, c] = a[r, c]
            c_mat[r, r] += sigma2[k]
        _cholesky(c_mat, l)
        sd_e = math.sqrt(sigma2[k])
        for i in range(n):
            resid[i] = y[k, i] - sd_e * z[m * k1 + i * k1 + k]
        for j in range(m):
            u0 = math.sqrt(var[j]) * z[j * k1 + k]
            w[j, k] = u0
            for i in range(n):
                resid[i] -= phi[j, i] * u0
        _cho_solve(l, resid)
        for j in range(m):
            acc = 0.0
            for i in range(n):
                acc += phi[j, i] * resid[i]
            w[j, k] += var[j] * acc


@njit(cache=True)
def _draw_sigma2_given_w(state, phi, y, w, a_post, b_rate, sigma2):
    """σ_k² ~ Inv-Gamma(a_post, b + ½‖w̃_k − Φᵀ w_k‖²), a_post = a + N/2."""
    m, n = phi.shape
    k1 = y.shape[0]
    for k in range(k1):
        rss = 0.0
        for i in range(n):
            pred = 0.0
            for j in range(m):
                pred += phi[j, i] * w[j, k]
            d = y[k, i] - pred
            rss += d * d
        sigma2[k] = _inv_gamma(state, a_post, b_rate + 0.5 * rss)


@njit(cache=True)
def paper_log_odds(w_j, logit_prior_j, spike, slab):
    """log p(γ_j = 1 | w_j) − log p(γ_j = 0 | w_j): the slab-versus-spike density ratio of the
    whole vector w_j (K1,) over the shape parameters, plus the prior log-odds."""
    k1 = w_j.shape[0]
    ss = 0.0
    for k in range(k1):
        ss += w_j[k] * w_j[k]
    return (logit_prior_j - 0.5 * k1 * math.log(slab / spike)
            + 0.5 * (1.0 / spike - 1.0 / slab) * ss)


# --- one problem, one sweep ----------------------------------------------------------------------
@njit(cache=True)
def _selected_gram(phi, gram0, gamma, spike, slab, a):
    """a (N, N) ← A = Φᵀ D_γ Φ = ŝ² ΦᵀΦ + (š² − ŝ²) Σ_{γ_j = 1} φ_j φ_jᵀ, gram0 = ΦᵀΦ."""
    m, n = phi.shape
    span = slab - spike
    for r in range(n):
        for c in range(n):
            a[r, c] = spike * gram0[r, c]
    for j in range(m):
        if gamma[j] > 0.5:
            for r in range(n):
                pr = span * phi[j, r]
                for c in range(n):
                    a[r, c] += pr * phi[j, c]


@njit(cache=True)
def _collapsed_sweep(phi, y, yt, gram0, logit_prior, gamma, sigma2, spike, slab, a_post,
                     b_rate, state, sample_w, w, prob, var, a, chol, dinv, zs, x, q, r, f, g,
                     work, ft_y, h, z):
    """One collapsed sweep of one problem, in place; returns the number of γ_j that flipped."""
    m, n = phi.shape
    _selected_gram(phi, gram0, gamma, spike, slab, a)
    shifted_factors(a, n, yt, sigma2, chol, dinv, zs)
    span = slab - spike
    flips = 0
    for j in range(m):
        g_j = gamma[j]
        delta = span if g_j < 0.5 else -span
        diff = flip_log_lik_ratio(phi[j], chol, dinv, zs, delta, x, q, r)  # other − current
        llr = diff if g_j < 0.5 else -diff  # log p(w̃ | γ_j = 1) − log p(w̃ | γ_j = 0)
        p1 = _sigmoid(logit_prior[j] + llr)
        prob[j] = p1
        new = 1.0 if _uniform(state) < p1 else 0.0
        if new != g_j:
            gamma[j] = new
            for rr in range(n):
                dr = delta * phi[j, rr]
                for c in range(n):
                    a[rr, c] += dr * phi[j, c]
            shifted_factors(a, n, yt, sigma2, chol, dinv, zs)
            flips += 1
    if sample_w:
        k1 = y.shape[0]
        _set_variances(gamma, spike, slab, var)
        _fill_normal(state, z, (m + n) * k1)
        _gram(phi, var, a)
        _draw_weights(phi, y, var, a, sigma2, z, w, f, g, h[:, 0])
        _draw_sigma2_given_w(state, phi, y, w, a_post, b_rate, sigma2)
    else:
        _draw_sigma2_collapsed(state, yt, a, sigma2, a_post, b_rate, f, g, work, ft_y, h, chol,
                               dinv, z, q)
    return flips


@njit(cache=True)
def _paper_sweep(phi, y, logit_prior, gamma, sigma2, w, spike, slab, a_post, b_rate, state,
                 prob, var, a, z, c_mat, l, resid):
    """One sweep of the paper's kernel for one problem, in place; returns the number of flips."""
    m, n = phi.shape
    k1 = y.shape[0]
    _set_variances(gamma, spike, slab, var)
    _gram(phi, var, a)
    _fill_normal(state, z, (m + n) * k1)
    _draw_weights(phi, y, var, a, sigma2, z, w, c_mat, l, resid)
    _draw_sigma2_given_w(state, phi, y, w, a_post, b_rate, sigma2)
    flips = 0
    for j in range(m):
        p1 = _sigmoid(paper_log_odds(w[j], logit_prior[j], spike, slab))
        prob[j] = p1
        new = 1.0 if _uniform(state) < p1 else 0.0
        if new != gamma[j]:
            flips += 1
        gamma[j] = new
    return flips


# --- one problem, S sweeps -----------------------------------------------------------------------
@njit(cache=True)
def _accumulate(s, n_warmup, gamma, prob, gamma_sum, prob_sum):
    if s >= n_warmup:
        for j in range(gamma.shape[0]):
            gamma_sum[j] += gamma[j]
            prob_sum[j] += prob[j]


@njit(cache=True)
def _collapsed_chain(phi, y, logit_prior, gamma, sigma2, spike, slab, a_post, b_rate, keys,
                     index, n_warmup, sample_w, w, prob, gamma_sum, prob_sum):
    m, n = phi.shape
    k1 = y.shape[0]
    state = np.empty(1, dtype=np.uint64)
    yt = np.ascontiguousarray(y.T)
    gram0 = np.empty((n, n))
    _gram(phi, np.ones(m), gram0)
    var = np.empty(m)
    a = np.empty((n, n))
    chol = np.zeros((n, n, k1))
    dinv = np.empty((n, k1))
    zs = np.empty((n, k1))
    x = np.empty((n, k1))
    q = np.empty(k1)
    r = np.empty(k1)
    f = np.empty((n, n))
    g = np.empty((n, n))
    work = np.empty((n, n))
    ft_y = np.empty((n, k1))
    h = np.empty((n, k1))
    z = np.empty((m + n) * k1 if sample_w else n * k1)
    flips = 0
    for s in range(keys.shape[0]):
        _seed(state, keys[s], index)
        flips += _collapsed_sweep(phi, y, yt, gram0, logit_prior, gamma, sigma2, spike, slab,
                                  a_post, b_rate, state, sample_w, w, prob, var, a, chol, dinv,
                                  zs, x, q, r, f, g, work, ft_y, h, z)
        _accumulate(s, n_warmup, gamma, prob, gamma_sum, prob_sum)
    return flips


@njit(cache=True)
def _paper_chain(phi, y, logit_prior, gamma, sigma2, w, spike, slab, a_post, b_rate, keys,
                 index, n_warmup, prob, gamma_sum, prob_sum):
    m, n = phi.shape
    k1 = y.shape[0]
    state = np.empty(1, dtype=np.uint64)
    var = np.empty(m)
    a = np.empty((n, n))
    z = np.empty((m + n) * k1)
    c_mat = np.empty((n, n))
    l = np.empty((n, n))
    resid = np.empty(n)
    flips = 0
    for s in range(keys.shape[0]):
        _seed(state, keys[s], index)
        flips += _paper_sweep(phi, y, logit_prior, gamma, sigma2, w, spike, slab, a_post,
                              b_rate, state, prob, var, a, z, c_mat, l, resid)
        _accumulate(s, n_warmup, gamma, prob, gamma_sum, prob_sum)
    return flips


# --- B problems, S sweeps -------------------------------------------------------------------------
# The serial and the parallel batch loops are two functions, not one function compiled twice:
# numba's on-disk cache is keyed by the Python function, not by its flags, so one function
# compiled serially and in parallel shares one cache entry, and whichever compiled first is what
# every later process loads (it was the serial loop: the "parallel" sweeps ran on one thread).
@njit(cache=True)
def _collapsed_serial(phi, y, logit_prior, gamma, sigma2, spike, slab, a_post, b_rate, keys,
                      n_warmup, sample_w, w, prob, gamma_sum, prob_sum, flips):
    for bi in range(phi.shape[0]):
        flips[bi] = _collapsed_chain(phi[bi], y[bi], logit_prior[bi], gamma[bi], sigma2[bi],
                                     spike, slab, a_post, b_rate, keys, bi, n_warmup, sample_w,
                                     w[bi], prob[bi], gamma_sum[bi], prob_sum[bi])


@njit(cache=True, parallel=True)
def _collapsed_parallel(phi, y, logit_prior, gamma, sigma2, spike, slab, a_post, b_rate, keys,
                        n_warmup, sample_w, w, prob, gamma_sum, prob_sum, flips):
    for bi in prange(phi.shape[0]):
        flips[bi] = _collapsed_chain(phi[bi], y[bi], logit_prior[bi], gamma[bi], sigma2[bi],
                                     spike, slab, a_post, b_rate, keys, bi, n_warmup, sample_w,
                                     w[bi], prob[bi], gamma_sum[bi], prob_sum[bi])


@njit(cache=True)
def _paper_serial(phi, y, logit_prior, gamma, sigma2, w, spike, slab, a_post, b_rate, keys,
                  n_warmup, prob, gamma_sum, prob_sum, flips):
    for bi in range(phi.shape[0]):
        flips[bi] = _paper_chain(phi[bi], y[bi], logit_prior[bi], gamma[bi], sigma2[bi], w[bi],
                                 spike, slab, a_post, b_rate, keys, bi, n_warmup, prob[bi],
                                 gamma_sum[bi], prob_sum[bi])


@njit(cache=True, parallel=True)
def _paper_parallel(phi, y, logit_prior, gamma, sigma2, w, spike, slab, a_post, b_rate, keys,
                    n_warmup, prob, gamma_sum, prob_sum, flips):  # see _collapsed_serial
    for bi in prange(phi.shape[0]):
        flips[bi] = _paper_chain(phi[bi], y[bi], logit_prior[bi], gamma[bi], sigma2[bi], w[bi],
                                 spike, slab, a_post, b_rate, keys, bi, n_warmup, prob[bi],
                                 gamma_sum[bi], prob_sum[bi])


def runs_in_parallel(n_problems: int, n_sweeps: int) -> bool:
    """Whether a run of ``n_sweeps`` sweeps over ``n_problems`` problems uses numba's threads
    (as many as ``numba.get_num_threads()``, which ``runs.threads`` limits in sweeps)."""
    return n_problems >= 2 and n_problems * n_sweeps >= PARALLEL_MIN_WORK


def collapsed_run(phi, y, logit_prior, gamma, sigma2, spike, slab, a_post, b_rate, keys,
                  n_warmup, sample_w, w, prob, gamma_sum, prob_sum, flips):
    """S = len(keys) sweeps of the collapsed kernel over B problems, in place.

    Each sweep: γ_j | γ_−j, σ², w̃ for j = 1..M in turn (w integrated out), then either
    w | γ, σ², w̃ and σ² | w (``sample_w``) or σ² | γ, w̃ through the noise (module docstring).
    Shapes: phi (B, M, N), y (B, K1, N), logit_prior/gamma/prob (B, M), sigma2 (B, K1),
    w (B, M, K1), keys (S,) int64. ``prob`` receives p(γ_j = 1 | γ_−j, σ², w̃) of the last sweep;
    gamma_sum and prob_sum (B, M) are incremented by γ and that probability of every sweep
    s >= n_warmup; flips (B,) int64 ← the number of γ_j flips of each problem in the run.
    """
    run = (_collapsed_parallel if runs_in_parallel(phi.shape[0], keys.shape[0])
           else _collapsed_serial)
    run(phi, y, logit_prior, gamma, sigma2, spike, slab, a_post, b_rate, keys, n_warmup,
        sample_w, w, prob, gamma_sum, prob_sum, flips)


def paper_run(phi, y, logit_prior, gamma, sigma2, w, spike, slab, a_post, b_rate, keys,
              n_warmup, prob, gamma_sum, prob_sum, flips):
    """S = len(keys) sweeps of the paper's kernel over B problems, in place: w | γ, σ²; σ² | w;
    γ | w. Shapes and sums as in :func:`collapsed_run`; ``prob`` receives p(γ_j = 1 | w_j)."""
    run = _paper_parallel if runs_in_parallel(phi.shape[0], keys.shape[0]) else _paper_serial
    run(phi, y, logit_prior, gamma, sigma2, w, spike, slab, a_post, b_rate, keys, n_warmup,
        prob, gamma_sum, prob_sum, flips)


@njit(cache=True)
def _problem_factors(phi, y, gamma, sigma2, spike, slab):
    n = phi.shape[1]
    k1 = y.shape[0]
    a = np.empty((n, n))
    _gram(phi, prior_variances(gamma, spike, slab), a)
    chol, dinv, zs = np.zeros((n, n, k1)), np.empty((n, k1)), np.empty((n, k1))
    shifted_factors(a, n, np.ascontiguousarray(y.T), sigma2, chol, dinv, zs)
    return a, chol, dinv, zs


@njit(cache=True)
def collapsed_log_odds(phi, y, gamma, sigma2, logit_prior, spike, slab, j):
    """log p(γ_j = 1 | γ_−j, σ², w̃) − log p(γ_j = 0 | ·) for one problem, through the same
    factors and rank-one formula as the collapsed sweep (for tests)."""
    n = phi.shape[1]
    k1 = y.shape[0]
    _, chol, dinv, zs = _problem_factors(phi, y, gamma, sigma2, spike, slab)
    g = gamma[j]
    delta = (slab - spike) if g < 0.5 else (spike - slab)
    diff = flip_log_lik_ratio(phi[j], chol, dinv, zs, delta, np.empty((n, k1)), np.empty(k1),
                              np.empty(k1))
    return logit_prior[j] + (diff if g < 0.5 else -diff)


@njit(cache=True)
def collapsed_sigma2_draws(phi, y, gamma, sigma2, a_post, b_rate, spike, slab, key, count):
    """``count`` independent draws (count, K1) of σ² | γ, w̃ by the collapsed sweep's step, each
    from the given sigma2 (for tests)."""
    n = phi.shape[1]
    k1 = y.shape[0]
    a, chol, dinv, _ = _problem_factors(phi, y, gamma, sigma2, spike, slab)
    yt = np.ascontiguousarray(y.T)
    out = np.empty((count, k1))
    state = np.empty(1, dtype=np.uint64)
    f, g, work = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    for s in range(count):
        _seed(state, key, s)
        out[s] = sigma2
        _draw_sigma2_collapsed(state, yt, a, out[s], a_post, b_rate, f, g, work,
                               np.empty((n, k1)), np.empty((n, k1)), chol, dinv,
                               np.empty(n * k1), np.empty(k1))
    return out

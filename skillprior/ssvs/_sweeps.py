"""Compiled Gibbs sweeps for batches of independent SSVS problems (numba, float64).

Per batch element b (B problems in all): phi (M, N) normalised features, y (K1, N) = w̃ᵀ normalised
targets, gamma (M,) in {0, 1}, sigma2 (K1,), logit_prior (M,) = log p(γ_j=1) − log p(γ_j=0).
Everything is written as explicit loops over these tiny arrays: at N ≈ 5 a BLAS or LAPACK call
costs more than the arithmetic it does.

The collapsed sweep works in the eigenbasis of A = Φᵀ D_γ Φ (D_γ the weights' prior variances):
C_k = σ_k² I + A = V diag(σ_k² + λ) Vᵀ for every k, so the flip of one γ_j costs O(N·K1).

Random numbers: each sweep takes one 64-bit key (drawn by the caller from its seeded
``torch.Generator``); problem b hashes (key, b) into a splitmix64 stream. The result is the same
whatever the number of threads and whichever thread runs which problem.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

PARALLEL_MIN_BATCH = 64
"""Batches smaller than this run on one thread: a parallel region per sweep costs more than it
saves there, and far more when the other cores are busy."""

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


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
def _stream(key, index):
    """The random stream of problem ``index`` in the sweep keyed ``key``."""
    state = np.empty(1, dtype=np.uint64)
    state[0] = np.uint64(key) ^ (np.uint64(index) * _MIX2)
    _next_u64(state)
    return state


@njit(cache=True)
def _fill_normal(state, out):
    """Standard normals into the flat array ``out`` (Marsaglia's polar method, both outputs)."""
    n = out.shape[0]
    i = 0
    while i < n:
        u = 2.0 * _uniform(state) - 1.0
        v = 2.0 * _uniform(state) - 1.0
        r2 = u * u + v * v
        if r2 >= 1.0 or r2 == 0.0:
            continue
        f = math.sqrt(-2.0 * math.log(r2) / r2)
        out[i] = u * f
        if i + 1 < n:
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


@njit(cache=True)
def _standard_gamma(state, alpha):
    """Gamma(alpha, 1) for alpha >= 1 (Marsaglia & Tsang, 2000)."""
    d = alpha - 1.0 / 3.0
    c = 1.0 / math.sqrt(9.0 * d)
    while True:
        x = _one_normal(state)
        v = 1.0 + c * x
        if v <= 0.0:
            continue
        v = v * v * v
        u = 1.0 - _uniform(state)
        if math.log(u) < 0.5 * x * x + d - d * v + d * math.log(v):
            return d * v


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
    for j in range(gamma.shape[0]):
        var[j] = slab if gamma[j] > 0.5 else spike
    return var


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
def jacobi_eigh(a, lam, v):
    """Eigen-decomposition of the symmetric a (N, N) by cyclic Jacobi rotations (a is destroyed).

    lam (N,) ← eigenvalues, v (N, N) ← orthonormal eigenvectors as columns: a = v diag(lam) vᵀ.
    """
    n = a.shape[0]
    for r in range(n):
        for c in range(n):
            v[r, c] = 0.0
        v[r, r] = 1.0
    total = 0.0
    for r in range(n):
        for c in range(n):
            total += a[r, c] * a[r, c]
    for _ in range(60):
        off = 0.0
        for p in range(n - 1):
            for q in range(p + 1, n):
                off += a[p, q] * a[p, q]
        if off <= 1e-30 * total or off == 0.0:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = a[p, q]
                if apq == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    akp = a[k, p]
                    akq = a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(n):
                    apk = a[p, k]
                    aqk = a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
                for k in range(n):
                    vkp = v[k, p]
                    vkq = v[k, q]
                    v[k, p] = c * vkp - s * vkq
                    v[k, q] = s * vkp + c * vkq
    for r in range(n):
        lam[r] = max(a[r, r], 0.0)  # A is PSD: clip round-off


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


# --- conditionals shared by the sweeps ---------------------------------------------------------
@njit(cache=True)
def eigen_state(phi, y, var, a, lam, v, tproj, sproj):
    """Eigenbasis of A = Φᵀ diag(var) Φ: lam (N,), v (N, N), tproj = Φ V (M, N) (row j is
    Vᵀφ_j) and sproj = Vᵀ yᵀ (N, K1). ``a`` (N, N) is scratch."""
    m, n = phi.shape
    k1 = y.shape[0]
    _gram(phi, var, a)
    jacobi_eigh(a, lam, v)
    for j in range(m):
        for i in range(n):
            acc = 0.0
            for r in range(n):
                acc += v[r, i] * phi[j, r]
            tproj[j, i] = acc
    for i in range(n):
        for k in range(k1):
            acc = 0.0
            for r in range(n):
                acc += v[r, i] * y[k, r]
            sproj[i, k] = acc


@njit(cache=True)
def spectral_weights(lam, sproj, sigma2, inv, sinv):
    """inv (N, K1) ← 1 / (σ_k² + λ_i) and sinv (N, K1) ← s_ik / (σ_k² + λ_i)."""
    n, k1 = sproj.shape
    for i in range(n):
        for k in range(k1):
            inv[i, k] = 1.0 / (sigma2[k] + lam[i])
            sinv[i, k] = sproj[i, k] * inv[i, k]


@njit(cache=True)
def marginal_precisions(v, inv, prec):
    """prec (K1, N, N) ← C_k⁻¹ = V diag(inv[:, k]) Vᵀ for every k."""
    n, k1 = inv.shape
    for k in range(k1):
        for r in range(n):
            for c in range(r, n):
                acc = 0.0
                for i in range(n):
                    acc += v[r, i] * inv[i, k] * v[c, i]
                prec[k, r, c] = acc
                prec[k, c, r] = acc


@njit(cache=True)
def flip_log_lik_ratio_eigen(t_j, inv, sinv, delta):
    """:func:`flip_log_lik_ratio` in the eigenbasis of A, valid while the basis is current:
    t_j (N,) = Vᵀφ_j and inv, sinv (N, K1) from :func:`spectral_weights`, so that
    q_k = Σ_i t_i² / (σ_k² + λ_i) and r_k = Σ_i t_i s_ik / (σ_k² + λ_i) cost O(N) each."""
    n, k1 = inv.shape
    det = 1.0
    quad = 0.0
    for k in range(k1):
        q = 0.0
        r = 0.0
        for i in range(n):
            q += t_j[i] * t_j[i] * inv[i, k]
            r += t_j[i] * sinv[i, k]
        d = 1.0 + delta * q
        det *= d
        quad += r * r / d
    return -0.5 * (math.log(det) - delta * quad)


@njit(cache=True)
def flip_log_lik_ratio(phi_j, y, prec, delta, u, denom):
    """log p(w̃ | γ with feature j's prior variance moved by ``delta``) − log p(w̃ | γ).

    phi_j (N,), y (K1, N), prec (K1, N, N) = C_k⁻¹. With u_k = C_k⁻¹ φ_j (stored in u (K1, N)),
    q_k = φ_jᵀ u_k and r_k = w̃_kᵀ u_k, the matrix determinant lemma and Sherman-Morrison on
    C_k + δ φ_j φ_jᵀ give −½ Σ_k [log(1 + δ q_k) − δ r_k² / (1 + δ q_k)]; denom (K1,) ← 1 + δ q_k.
    """
    k1, n = y.shape
    det = 1.0
    quad = 0.0
    for k in range(k1):
        q = 0.0
        r = 0.0
        for i in range(n):
            acc = 0.0
            for c in range(n):
                acc += prec[k, i, c] * phi_j[c]
            u[k, i] = acc
            q += phi_j[i] * acc
            r += y[k, i] * acc
        d = 1.0 + delta * q
        denom[k] = d
        det *= d
        quad += r * r / d
    return -0.5 * (math.log(det) - delta * quad)


@njit(cache=True)
def _sherman_morrison(prec, u, denom, delta):
    """prec_k ← (C_k + δ φ φᵀ)⁻¹ = prec_k − δ u_k u_kᵀ / (1 + δ q_k), for every k."""
    k1, n = u.shape
    for k in range(k1):
        c = delta / denom[k]
        for r in range(n):
            cu = c * u[k, r]
            for col in range(n):
                prec[k, r, col] -= cu * u[k, col]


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
def _draw_sigma2_given_w(state, phi, y, w, a_shape, b_rate, sigma2):
    """σ_k² ~ Inv-Gamma(a + N/2, b + ½‖w̃_k − Φᵀ w_k‖²)."""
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
        sigma2[k] = _inv_gamma(state, a_shape + 0.5 * n, b_rate + 0.5 * rss)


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


# --- the sweeps --------------------------------------------------------------------------------
@njit(cache=True)
def _collapsed_one(phi, y, logit_prior, gamma, sigma2, spike, slab, a_shape, b_rate, key, index,
                   sample_w, w, prob, lam, v, tproj, sproj, fresh):
    m, n = phi.shape
    k1 = y.shape[0]
    state = _stream(key, index)
    var = prior_variances(gamma, spike, slab)
    a = np.empty((n, n))
    if fresh[0]:  # the eigenbasis depends on γ only, so it is kept from sweep to sweep
        eigen_state(phi, y, var, a, lam, v, tproj, sproj)
        fresh[0] = 0
    inv = np.empty((n, k1))
    sinv = np.empty((n, k1))
    spectral_weights(lam, sproj, sigma2, inv, sinv)
    # Until the first flip of the sweep the eigenbasis is current and each conditional costs
    # O(N·K1); after it, explicit precisions C_k⁻¹ are kept up to date by rank-one updates.
    prec = np.empty((k1, n, n))
    u = np.empty((k1, n))
    denom = np.empty(k1)
    span = slab - spike
    flipped = False
    for j in range(m):
        g = gamma[j]
        delta = span if g < 0.5 else -span
        if flipped:
            diff = flip_log_lik_ratio(phi[j], y, prec, delta, u, denom)  # other − current
        else:
            diff = flip_log_lik_ratio_eigen(tproj[j], inv, sinv, delta)
        llr = diff if g < 0.5 else -diff  # log p(w̃ | γ_j = 1) − log p(w̃ | γ_j = 0)
        p1 = _sigmoid(logit_prior[j] + llr)
        prob[j] = p1
        new = 1.0 if _uniform(state) < p1 else 0.0
        if new != g:
            if not flipped:
                marginal_precisions(v, inv, prec)
                flip_log_lik_ratio(phi[j], y, prec, delta, u, denom)  # u, denom for the update
                flipped = True
            gamma[j] = new
            var[j] = slab if new > 0.5 else spike
            _sherman_morrison(prec, u, denom, delta)
    if flipped:  # a fresh eigenbasis for the new γ (from scratch: no drift across sweeps)
        eigen_state(phi, y, var, a, lam, v, tproj, sproj)
        spectral_weights(lam, sproj, sigma2, inv, sinv)
    if sample_w:
        z = np.empty((m + n) * k1)
        _fill_normal(state, z)
        _gram(phi, var, a)
        _draw_weights(phi, y, var, a, sigma2, z, w, np.empty((n, n)), np.empty((n, n)),
                      np.empty(n))
        _draw_sigma2_given_w(state, phi, y, w, a_shape, b_rate, sigma2)
    else:
        # σ² through the signal z_k = Φᵀ w_k (w integrated out), in the eigenbasis:
        # ζ_i | · ~ N(λ_i s_i / (λ_i + σ²), λ_i σ² / (λ_i + σ²)), then σ_k² | z_k.
        z = np.empty(n * k1)
        _fill_normal(state, z)
        for k in range(k1):
            rss = 0.0
            for i in range(n):
                mean = lam[i] * sinv[i, k]
                sd = math.sqrt(lam[i] * sigma2[k] * inv[i, k])
                e = sproj[i, k] - (mean + sd * z[i * k1 + k])
                rss += e * e
            sigma2[k] = _inv_gamma(state, a_shape + 0.5 * n, b_rate + 0.5 * rss)


# The serial and the parallel batch loops are two functions, not one function compiled twice:
# numba's on-disk cache is keyed by the Python function, not by its flags, so one function
# compiled serially and in parallel shares one cache entry, and whichever compiled first is what
# every later process loads (it was the serial loop: the "parallel" sweeps ran on one thread).
@njit(cache=True)
def _collapsed_serial(phi, y, logit_prior, gamma, sigma2, spike, slab, a_shape, b_rate, key,
                      sample_w, w, prob, lam, v, tproj, sproj, fresh):
    for bi in range(phi.shape[0]):
        _collapsed_one(phi[bi], y[bi], logit_prior[bi], gamma[bi], sigma2[bi], spike, slab,
                       a_shape, b_rate, key, bi, sample_w, w[bi], prob[bi], lam[bi], v[bi],
                       tproj[bi], sproj[bi], fresh[bi:bi + 1])


@njit(cache=True, parallel=True)
def _collapsed_parallel(phi, y, logit_prior, gamma, sigma2, spike, slab, a_shape, b_rate, key,
                        sample_w, w, prob, lam, v, tproj, sproj, fresh):
    for bi in prange(phi.shape[0]):
        _collapsed_one(phi[bi], y[bi], logit_prior[bi], gamma[bi], sigma2[bi], spike, slab,
                       a_shape, b_rate, key, bi, sample_w, w[bi], prob[bi], lam[bi], v[bi],
                       tproj[bi], sproj[bi], fresh[bi:bi + 1])


def collapsed_sweep(phi, y, logit_prior, gamma, sigma2, spike, slab, a_shape, b_rate, key,
                    sample_w, w, prob, lam, v, tproj, sproj, fresh):
    """One sweep of the collapsed kernel over B problems, in place.

    γ_j | γ_−j, σ², w̃ for j = 1..M in turn (w integrated out), then either w | γ, σ², w̃ and
    σ² | w (``sample_w``) or the signal z = Φᵀw | γ, σ², w̃ and σ² | z. Shapes: phi (B, M, N),
    y (B, K1, N), logit_prior/gamma/prob (B, M), sigma2 (B, K1), w (B, M, K1). ``prob`` receives
    p(γ_j = 1 | γ_−j, σ², w̃), the Rao-Blackwellised inclusion probability of this sweep.
    The eigenbasis of each problem (lam (B, N), v (B, N, N), tproj (B, M, N), sproj (B, N, K1))
    persists between sweeps; it is recomputed where ``fresh`` (B,) is nonzero.
    """
    run = _collapsed_parallel if phi.shape[0] >= PARALLEL_MIN_BATCH else _collapsed_serial
    run(phi, y, logit_prior, gamma, sigma2, spike, slab, a_shape, b_rate, key, sample_w, w,
        prob, lam, v, tproj, sproj, fresh)


@njit(cache=True)
def _paper_one(phi, y, logit_prior, gamma, sigma2, w, spike, slab, a_shape, b_rate, key, index,
               prob):
    m, n = phi.shape
    k1 = y.shape[0]
    state = _stream(key, index)
    var = prior_variances(gamma, spike, slab)
    a = np.empty((n, n))
    _gram(phi, var, a)
    z = np.empty((m + n) * k1)
    _fill_normal(state, z)
    _draw_weights(phi, y, var, a, sigma2, z, w, np.empty((n, n)), np.empty((n, n)),
                      np.empty(n))
    _draw_sigma2_given_w(state, phi, y, w, a_shape, b_rate, sigma2)
    for j in range(m):
        p1 = _sigmoid(paper_log_odds(w[j], logit_prior[j], spike, slab))
        prob[j] = p1
        gamma[j] = 1.0 if _uniform(state) < p1 else 0.0


@njit(cache=True)
def _paper_serial(phi, y, logit_prior, gamma, sigma2, w, spike, slab, a_shape, b_rate, key,
                  prob):
    for bi in range(phi.shape[0]):
        _paper_one(phi[bi], y[bi], logit_prior[bi], gamma[bi], sigma2[bi], w[bi], spike, slab,
                   a_shape, b_rate, key, bi, prob[bi])


@njit(cache=True, parallel=True)
def _paper_parallel(phi, y, logit_prior, gamma, sigma2, w, spike, slab, a_shape, b_rate, key,
                    prob):  # a function of its own: see _collapsed_serial
    for bi in prange(phi.shape[0]):
        _paper_one(phi[bi], y[bi], logit_prior[bi], gamma[bi], sigma2[bi], w[bi], spike, slab,
                   a_shape, b_rate, key, bi, prob[bi])


def paper_sweep(phi, y, logit_prior, gamma, sigma2, w, spike, slab, a_shape, b_rate, key, prob):
    """One sweep of the paper's kernel over B problems, in place: w | γ, σ²; σ² | w; γ | w.

    Shapes as in :func:`collapsed_sweep`. ``prob`` receives p(γ_j = 1 | w_j).
    """
    run = _paper_parallel if phi.shape[0] >= PARALLEL_MIN_BATCH else _paper_serial
    run(phi, y, logit_prior, gamma, sigma2, w, spike, slab, a_shape, b_rate, key, prob)


@njit(cache=True)
def collapsed_log_odds(phi, y, gamma, sigma2, logit_prior, spike, slab, j):
    """log p(γ_j = 1 | γ_−j, σ², w̃) − log p(γ_j = 0 | ·) for one problem, through the same
    eigenbasis, precisions and rank-one formula as the collapsed sweep (for tests)."""
    m, n = phi.shape
    k1 = y.shape[0]
    var = prior_variances(gamma, spike, slab)
    lam = np.empty(n)
    v = np.empty((n, n))
    sproj = np.empty((n, k1))
    eigen_state(phi, y, var, np.empty((n, n)), lam, v, np.empty((m, n)), sproj)
    inv = np.empty((n, k1))
    spectral_weights(lam, sproj, sigma2, inv, np.empty((n, k1)))
    prec = np.empty((k1, n, n))
    marginal_precisions(v, inv, prec)
    g = gamma[j]
    delta = (slab - spike) if g < 0.5 else (spike - slab)
    diff = flip_log_lik_ratio(phi[j], y, prec, delta, np.empty((k1, n)), np.empty(k1))
    return logit_prior[j] + (diff if g < 0.5 else -diff)

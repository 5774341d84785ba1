"""The collapsed sweep across problems at SIMD speed: blocks of problems in structure-of-arrays
layout, the γ updates by Sherman-Morrison on the inverse covariances (numba, float64).

Same model, same conditionals as :mod:`skillprior.ssvs.sweeps` (its module docstring has the
notation): γ_j | γ_−j, σ², w̃ needs q_k = φ_jᵀ C_k⁻¹ φ_j and r_k = w̃_kᵀ C_k⁻¹ φ_j for the K1
covariances C_k = σ_k² I + A. Here the sweep holds C_k⁻¹ itself (N×N, both triangles): with
u_k = C_k⁻¹ φ_j, q_k = φ_j · u_k and r_k = w̃_k · u_k, and a flip of γ_j (A += δ φ_j φ_jᵀ) is the
rank-one update C_k⁻¹ −= δ u_k u_kᵀ / (1 + δ q_k), with no square root or division per entry. At
every sweep's start C_k⁻¹ is rebuilt from A (Cholesky, then L⁻ᵀ L⁻¹), so round-off cannot
accumulate over more than one sweep's M updates. σ² | γ, w̃ goes through the noise, as in the
per-problem kernel, but with the C_k⁻¹ at hand: ε_k ~ N(σ_k² C_k⁻¹ w̃_k, σ_k² (I − σ_k² C_k⁻¹))
(vectorised; :func:`_lane_noise_rss`), then σ_k² ~ Inv-Gamma(a + N/2, b + ½‖ε_k‖²); the normals
(ziggurat, :func:`_zig_normal`) and the Inv-Gamma draws (Marsaglia-Tsang) are rejection samplers
and run per problem, and a problem whose A is nearly singular takes
``sweeps._draw_sigma2_collapsed`` (pivoted, polar normals) instead.

Layout: a block of ``nl`` problems (lanes) is gathered into arrays whose last axis is the lane,
and the K1 shape parameters are folded in front of it (index k·nl + l), so that every arithmetic
loop runs over K1 · nl contiguous float64 with no branch: a γ flip is a per-lane coefficient
(δ/(1 + δq) where the lane flipped, 0 where it did not: x − 0·t = x exactly). The loops are
compiled with ``error_model="numpy"`` (no zero-division check, which would stop LLVM from
vectorising a loop with a division); their divisors are never zero (1 + δq > 0 and the
Cholesky pivots are positive for positive σ²). No fused multiply-add (numba does not contract),
and a lane's arithmetic never mixes with another's: a problem's draws do not depend on the block
it is in, the block's width or the thread that runs it.

Random numbers: problem b's stream in sweep s is the per-problem kernel's (splitmix64 keyed by
(key_s, b), ``sweeps._seed``); its first M numbers are the γ updates' uniforms (drawn for the
whole block at the sweep's start, vectorised), the σ² step continues the same stream (N·K1
ziggurat normals, then K1 Inv-Gamma draws).

These draws differ from the per-problem Cholesky kernel's (``sweeps.collapsed_run``) at
round-off level, so chains part after a while; both sample the same conditionals exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from skillprior.ssvs.sweeps import (
    _GOLDEN,
    _MIX1,
    _MIX2,
    _draw_sigma2_collapsed,
    _marsaglia_tsang,
    _next_u64,
    _seed,
    _uniform,
)

LANES = 32
"""Problems per block (the widest block; a batch is split into blocks of equal width ≤ LANES).
Fixed before any timing: 32 lanes × K1 = 5 give loops of 160 float64, long enough that LLVM's
runtime alias checks and loop set-up are a small part of each, and a block's arrays (≈ 170 kB at
M = 27, N' = 4) stay in the L2 cache."""

_OPTS = {"cache": True, "error_model": "numpy"}
_INV53 = 1.0 / 9007199254740992.0
_NOISE_PIVOT_MIN = 1e-8
"""The σ² step's unpivoted Cholesky of B_k = I − σ_k² C_k⁻¹ (eigenvalues λ/(λ + σ_k²) in (0, 1),
λ those of A) is used only where every pivot exceeds this (absolute: B is O(1)); a lane with a
smaller one (A nearly singular) redoes the step by ``sweeps``' pivoted factor of A, from the
same point of its stream. Fixed before any timing: round-off in B is ~1e-16 absolute."""


# --- per-block arithmetic (every loop over the lanes, or over K1 · lanes) ----------------------
@njit(cache=True, inline="always")
def _packed(r, c, n):
    """Row of entry (r, c), r <= c, of a symmetric N×N matrix stored as its upper triangle."""
    return r * n - (r * (r - 1)) // 2 + (c - r)


@njit(**_OPTS)
def _lane_gram(ph, gram0, gam, spike, span, a):
    """a (N, N, nl) ← A = ŝ² ΦᵀΦ + (š² − ŝ²) Σ_{γ_j = 1} φ_j φ_jᵀ per lane; ph (M, N, nl),
    gram0 (N, N, nl) = ΦᵀΦ, gam (M, nl)."""
    m, n, nl = ph.shape
    for r in range(n):
        for c in range(n):
            for l in range(nl):
                a[r, c, l] = spike * gram0[r, c, l]
    for j in range(m):
        for r in range(n):
            for c in range(n):
                for l in range(nl):
                    pr = span * ph[j, r, l] if gam[j, l] > 0.5 else 0.0
                    a[r, c, l] += pr * ph[j, c, l]


@njit(**_OPTS)
def _lane_gram4(ph, gram0, gam, spike, span, a):
    """:func:`_lane_gram` for N = 4, one pass over the lanes per feature, the same operations in
    the same order (so the same bits)."""
    m, n, nl = ph.shape
    for r in range(n):
        for c in range(n):
            for l in range(nl):
                a[r, c, l] = spike * gram0[r, c, l]
    for j in range(m):
        for l in range(nl):
            on = gam[j, l] > 0.5
            p0, p1, p2, p3 = ph[j, 0, l], ph[j, 1, l], ph[j, 2, l], ph[j, 3, l]
            s0 = span * p0 if on else 0.0
            s1 = span * p1 if on else 0.0
            s2 = span * p2 if on else 0.0
            s3 = span * p3 if on else 0.0
            a[0, 0, l] += s0 * p0
            a[0, 1, l] += s0 * p1
            a[0, 2, l] += s0 * p2
            a[0, 3, l] += s0 * p3
            a[1, 0, l] += s1 * p0
            a[1, 1, l] += s1 * p1
            a[1, 2, l] += s1 * p2
            a[1, 3, l] += s1 * p3
            a[2, 0, l] += s2 * p0
            a[2, 1, l] += s2 * p1
            a[2, 2, l] += s2 * p2
            a[2, 3, l] += s2 * p3
            a[3, 0, l] += s3 * p0
            a[3, 1, l] += s3 * p1
            a[3, 2, l] += s3 * p2
            a[3, 3, l] += s3 * p3


@njit(**_OPTS)
def _lane_inverses(a, s2, cinv, lf, ld, acc):
    """cinv (N(N+1)/2, K1·nl) ← (σ_k² I + A)⁻¹, packed (:func:`_packed`), for every shape
    parameter k and lane l (index k·nl + l), through the Cholesky factor L and L⁻¹.
    a (N, N, nl); s2 (K1·nl,); lf (N, N, K1·nl) and ld (N, K1·nl) ← L and 1/diag(L) (lf's strict
    lower triangle, then L⁻¹ in place); acc (K1·nl,) scratch."""
    n, _, nl = a.shape
    kn = s2.shape[0]
    k1 = kn // nl
    for i in range(n):  # Cholesky of C_k, every (k, l) at once
        for jj in range(i + 1):
            for k in range(k1):
                for l in range(nl):
                    acc[k * nl + l] = a[i, jj, l]
            for c in range(jj):
                for x in range(kn):
                    acc[x] -= lf[i, c, x] * lf[jj, c, x]
            if i == jj:
                for x in range(kn):
                    ld[i, x] = 1.0 / math.sqrt(acc[x] + s2[x])
            else:
                for x in range(kn):
                    lf[i, jj, x] = acc[x] * ld[jj, x]
    for i in range(n):  # lf ← L⁻¹ (lower), row by row: (L⁻¹)_ij = −(1/L_ii) Σ_c L_ic (L⁻¹)_cj
        for jj in range(i):
            for x in range(kn):
                acc[x] = 0.0
            for c in range(jj, i):
                if c == jj:
                    for x in range(kn):
                        acc[x] -= lf[i, c, x] * ld[jj, x]
                else:
                    for x in range(kn):
                        acc[x] -= lf[i, c, x] * lf[c, jj, x]
            for x in range(kn):
                lf[i, jj, x] = acc[x] * ld[i, x]
    for r in range(n):  # C⁻¹ = L⁻ᵀ L⁻¹: (C⁻¹)_rc = Σ_{i ≥ max(r, c)} (L⁻¹)_ir (L⁻¹)_ic
        for c in range(r, n):
            for x in range(kn):
                acc[x] = ld[c, x] * (ld[c, x] if r == c else lf[c, r, x])
            for i in range(c + 1, n):
                for x in range(kn):
                    acc[x] += lf[i, r, x] * lf[i, c, x]
            p = _packed(r, c, n)
            for x in range(kn):
                cinv[p, x] = acc[x]


@njit(**_OPTS)
def _lane_uniforms(st, keys_s, start, unif):
    """Seed each lane's stream for this sweep (``sweeps._seed`` of (key, start + l)) and draw
    its first M uniforms: st (nl,) uint64 ← the states after them, unif (M, nl)."""
    m, nl = unif.shape
    key = np.uint64(keys_s)
    for l in range(nl):
        st[l] = (key ^ (np.uint64(start + l) * _MIX2)) + _GOLDEN  # _seed's discarded draw
    for j in range(m):
        for l in range(nl):
            z = st[l] + _GOLDEN
            st[l] = z
            z = (z ^ (z >> np.uint64(30))) * _MIX1
            z = (z ^ (z >> np.uint64(27))) * _MIX2
            z = z ^ (z >> np.uint64(31))
            unif[j, l] = float(z >> np.uint64(11)) * _INV53


@njit(**_OPTS)
def _lane_quadratics(cinv, phk_j, ytk, u, q, rr):
    """u (N, K1·nl) ← C_k⁻¹ φ_j, q ← φ_j · u, rr ← w̃_k · u; cinv (N(N+1)/2, K1·nl) packed
    (:func:`_packed`), phk_j (N, K1·nl) is φ_j repeated for every k, ytk (N, K1·nl) = w̃."""
    n, kn = phk_j.shape
    for x in range(kn):
        q[x] = 0.0
        rr[x] = 0.0
    for r in range(n):
        for x in range(kn):
            u[r, x] = cinv[_packed(0, r, n), x] * phk_j[0, x]
        for c in range(1, n - 1):
            p = _packed(c, r, n) if c < r else _packed(r, c, n)
            for x in range(kn):
                u[r, x] += cinv[p, x] * phk_j[c, x]
        if n > 1:  # the last term, with q and r taken in the same pass
            p = _packed(r, n - 1, n)
            for x in range(kn):
                ur = u[r, x] + cinv[p, x] * phk_j[n - 1, x]
                u[r, x] = ur
                q[x] += phk_j[r, x] * ur
                rr[x] += ytk[r, x] * ur
        else:
            for x in range(kn):
                q[x] += phk_j[r, x] * u[r, x]
                rr[x] += ytk[r, x] * u[r, x]


@njit(**_OPTS)
def _lane_quadratics4(cinv, phk_j, ytk, u, q, rr):
    """:func:`_lane_quadratics` for N = 4 in one pass over K1 · nl, the same operations in the
    same order (so the same bits): N = 5 demos, centred."""
    kn = phk_j.shape[1]
    for x in range(kn):
        p0, p1, p2, p3 = phk_j[0, x], phk_j[1, x], phk_j[2, x], phk_j[3, x]
        c00, c01, c02, c03 = cinv[0, x], cinv[1, x], cinv[2, x], cinv[3, x]
        c11, c12, c13 = cinv[4, x], cinv[5, x], cinv[6, x]
        c22, c23, c33 = cinv[7, x], cinv[8, x], cinv[9, x]
        u0 = c00 * p0 + c01 * p1 + c02 * p2 + c03 * p3
        u1 = c01 * p0 + c11 * p1 + c12 * p2 + c13 * p3
        u2 = c02 * p0 + c12 * p1 + c22 * p2 + c23 * p3
        u3 = c03 * p0 + c13 * p1 + c23 * p2 + c33 * p3
        u[0, x] = u0
        u[1, x] = u1
        u[2, x] = u2
        u[3, x] = u3
        q[x] = 0.0 + p0 * u0 + p1 * u1 + p2 * u2 + p3 * u3
        rr[x] = 0.0 + ytk[0, x] * u0 + ytk[1, x] * u1 + ytk[2, x] * u2 + ytk[3, x] * u3


@njit(**_OPTS)
def _lane_downdate4(cinv, u, coef_l, dd, wu):
    """:func:`_lane_downdate` for N = 4 in one pass, the same operations (so the same bits)."""
    kn = u.shape[1]
    nl = coef_l.shape[0]
    k1 = kn // nl
    for k in range(k1):
        for l in range(nl):
            wu[0, k * nl + l] = coef_l[l] * dd[k * nl + l]
    for x in range(kn):
        c = wu[0, x]
        u0, u1, u2, u3 = u[0, x], u[1, x], u[2, x], u[3, x]
        w0, w1, w2, w3 = c * u0, c * u1, c * u2, c * u3
        cinv[0, x] -= w0 * u0
        cinv[1, x] -= w0 * u1
        cinv[2, x] -= w0 * u2
        cinv[3, x] -= w0 * u3
        cinv[4, x] -= w1 * u1
        cinv[5, x] -= w1 * u2
        cinv[6, x] -= w1 * u3
        cinv[7, x] -= w2 * u2
        cinv[8, x] -= w2 * u3
        cinv[9, x] -= w3 * u3


@njit(**_OPTS)
def _lane_ratio_terms(dl, q, rr, dd, det, quad):
    """Per lane: det = Π_k (1 + δ q_k), quad = Σ_k r_k² / (1 + δ q_k) (k in order), and
    dd (K1·nl,) ← 1 / (1 + δ q_k); dl (nl,) is δ = ±(š² − ŝ²), the move of feature j's prior
    variance."""
    nl = dl.shape[0]
    k1 = q.shape[0] // nl
    for l in range(nl):
        det[l] = 1.0
        quad[l] = 0.0
    for k in range(k1):
        for l in range(nl):
            x = k * nl + l
            d = 1.0 + dl[l] * q[x]
            inv = 1.0 / d
            dd[x] = inv
            det[l] *= d
            quad[l] += rr[x] * rr[x] * inv


@njit(**_OPTS)
def _lane_downdate(cinv, u, coef_l, dd, wu):
    """C_k⁻¹ −= c_k u_k u_kᵀ with c_k = coef_l / (1 + δ q_k) per lane, dd = 1 / (1 + δ q_k)
    (coef_l = δ where the lane's γ_j flipped, 0 where it did not: those lanes' C⁻¹ stay exactly
    as they are); cinv packed, wu (N, K1·nl) scratch ← c_k u_k."""
    n, kn = u.shape
    nl = coef_l.shape[0]
    k1 = kn // nl
    for k in range(k1):
        for l in range(nl):
            wu[0, k * nl + l] = coef_l[l] * dd[k * nl + l]
    for r in range(n - 1, -1, -1):  # row 0 last: it holds c_k until then
        for x in range(kn):
            wu[r, x] = wu[0, x] * u[r, x]
    for r in range(n):
        for c in range(r, n):
            p = _packed(r, c, n)
            for x in range(kn):
                cinv[p, x] -= wu[r, x] * u[c, x]


@njit(**_OPTS)
def _lane_noise_rss(cinv, ytk, s2, z, acc, lb, piv, rss):
    """rss (K1·nl,) ← ‖ε_k‖² for one draw of the noise ε_k | γ, σ², w̃ ~ N(σ_k² C_k⁻¹ w̃_k,
    σ_k² B_k), B_k = I − σ_k² C_k⁻¹ (= A C_k⁻¹, the Woodbury form of ``sweeps``' σ² step), as
    ε_k = σ_k² C_k⁻¹ w̃_k + σ_k L_k ξ_k with B_k = L_k L_kᵀ (Cholesky, not pivoted) and
    z (N, K1·nl) = ξ standard normals. piv (N, K1·nl) ← B's Cholesky pivots (before the square
    root): a lane with one at or below ``_NOISE_PIVOT_MIN`` must redo its step the pivoted way.
    cinv packed, ytk (N, K1·nl) = w̃; acc (K1·nl,) and lb (N, N, K1·nl) scratch."""
    n, kn = ytk.shape
    for i in range(n):
        for jj in range(i + 1):
            p = _packed(jj, i, n)
            eye = 1.0 if i == jj else 0.0
            for x in range(kn):
                acc[x] = eye - s2[x] * cinv[p, x]
            for c in range(jj):
                for x in range(kn):
                    acc[x] -= lb[i, c, x] * lb[jj, c, x]
            if i == jj:
                for x in range(kn):
                    v = acc[x]
                    piv[i, x] = v
                    lb[i, i, x] = math.sqrt(v if v > _NOISE_PIVOT_MIN else _NOISE_PIVOT_MIN)
            else:
                for x in range(kn):
                    lb[i, jj, x] = acc[x] / lb[jj, jj, x]
    for x in range(kn):
        rss[x] = 0.0
    for i in range(n):
        for x in range(kn):  # acc ← (C⁻¹ w̃)_i
            acc[x] = cinv[_packed(0, i, n), x] * ytk[0, x]
        for c in range(1, n):
            p = _packed(c, i, n) if c < i else _packed(i, c, n)
            for x in range(kn):
                acc[x] += cinv[p, x] * ytk[c, x]
        for x in range(kn):
            acc[x] = s2[x] * acc[x]
        for c in range(i + 1):
            for x in range(kn):
                acc[x] += math.sqrt(s2[x]) * lb[i, c, x] * z[c, x]
        for x in range(kn):
            rss[x] += acc[x] * acc[x]


@njit(**_OPTS)
def _sigmoid(x):
    if x >= 0.0:
        return 1.0 / (1.0 + math.exp(-x))
    e = math.exp(x)
    return e / (1.0 + e)


# --- normals and Inv-Gamma draws for the σ² step -------------------------------------------------
def _ziggurat_tables(blocks=128, r=3.442619855899, v=9.91256303526217e-3):
    """Doornik's (2005) ZIGNOR tables for the standard normal: x (blocks + 1,) the layers'
    edges (x[0] = V / f(R) the base strip's width, x[1] = R, x[blocks] = 0) and ratio (blocks,)
    = x[i + 1] / x[i]."""
    x = np.zeros(blocks + 1)
    f = math.exp(-0.5 * r * r)
    x[0], x[1] = v / f, r
    for i in range(2, blocks):
        x[i] = math.sqrt(-2.0 * math.log(v / x[i - 1] + f))
        f = math.exp(-0.5 * x[i] * x[i])
    return x, x[1:] / x[:-1]


_ZIG_X, _ZIG_RATIO = _ziggurat_tables()
_ZIG_R = float(_ZIG_X[1])


@njit(**_OPTS)
def _zig_normal(state):
    """One standard normal by the ziggurat (Marsaglia & Tsang 2000, Doornik's 2005 ZIGNOR form:
    the layer from 7 low bits, the abscissa from the top 53 bits of the same 64-bit draw; the
    tail beyond R by Marsaglia's 1964 method): exact, and ≈ 1.02 draws per normal."""
    while True:
        z = _next_u64(state)
        i = int(z & np.uint64(127))
        u = 2.0 * (float(z >> np.uint64(11)) * _INV53) - 1.0
        if abs(u) < _ZIG_RATIO[i]:
            return u * _ZIG_X[i]
        if i == 0:  # the tail |x| > R
            while True:
                t = math.log(1.0 - _uniform(state)) / _ZIG_R
                e = math.log(1.0 - _uniform(state))
                if -2.0 * e >= t * t:
                    return t - _ZIG_R if u < 0.0 else _ZIG_R - t
        x = u * _ZIG_X[i]
        f0 = math.exp(-0.5 * (_ZIG_X[i] * _ZIG_X[i] - x * x))
        f1 = math.exp(-0.5 * (_ZIG_X[i + 1] * _ZIG_X[i + 1] - x * x))
        if f1 + _uniform(state) * (f0 - f1) < 1.0:
            return x


@njit(**_OPTS)
def _zig_inv_gamma(state, alpha, beta):
    """Inv-Gamma(alpha, beta), alpha >= 1: ``sweeps._marsaglia_tsang`` (Marsaglia & Tsang 2000)
    with the ziggurat's normals."""
    return beta / _marsaglia_tsang(state, alpha, _zig_normal)


def zig_normals(key: int, count: int) -> np.ndarray:
    """``count`` ziggurat normals from the stream of (key, 0) (for tests)."""
    return _zig_fill(int(key), int(count))


@njit(**_OPTS)
def _zig_fill(key, count):
    state = np.empty(1, dtype=np.uint64)
    _seed(state, key, 0)
    out = np.empty(count)
    for i in range(count):
        out[i] = _zig_normal(state)
    return out


# --- one block, S sweeps -----------------------------------------------------------------------
@njit(**_OPTS)
def _block(phi, y, logit_prior, gamma, sigma2, spike, slab, a_post, b_rate, keys, n_warmup,
           prob, gamma_sum, prob_sum, flips, start, nl):
    """Problems start .. start + nl − 1 of the batch through every sweep (shapes as in
    :func:`lanes_run`), in place."""
    _, m, n = phi.shape
    k1 = y.shape[1]
    kn = k1 * nl
    span = slab - spike
    ph = np.empty((m, n, nl))
    phk = np.empty((m, n, kn))
    gram0 = np.zeros((n, n, nl))
    ytk = np.empty((n, kn))
    gam = np.empty((m, nl))
    lp = np.empty((m, nl))
    pr = np.empty((m, nl))
    gs = np.empty((m, nl))
    ps = np.empty((m, nl))
    s2 = np.empty(kn)
    nflip = np.zeros(nl, dtype=np.int64)
    for l in range(nl):  # gather: structure of arrays, lanes last
        b = start + l
        for j in range(m):
            gam[j, l] = gamma[b, j]
            lp[j, l] = logit_prior[b, j]
            pr[j, l] = prob[b, j]
            gs[j, l] = gamma_sum[b, j]  # the sums go on from where they stand, so S sweeps
            ps[j, l] = prob_sum[b, j]   # in several calls add up as in one
            for i in range(n):
                ph[j, i, l] = phi[b, j, i]
                for k in range(k1):
                    phk[j, i, k * nl + l] = phi[b, j, i]
        for k in range(k1):
            s2[k * nl + l] = sigma2[b, k]
            for i in range(n):
                ytk[i, k * nl + l] = y[b, k, i]
    for j in range(m):
        for r in range(n):
            for c in range(n):
                for l in range(nl):
                    gram0[r, c, l] += ph[j, r, l] * ph[j, c, l]
    # Features whose row of Φ is zero in every lane (constant features, and the rows a batch of
    # problems with different M is padded with): their conditional is the prior, p = σ(logit),
    # and a flip leaves A and C⁻¹ as they are. Skipping their algebra gives the same bits.
    blank = np.ones(m, dtype=np.bool_)
    for j in range(m):
        for i in range(n):
            for l in range(nl):
                if ph[j, i, l] != 0.0:
                    blank[j] = False
    a = np.empty((n, n, nl))
    cinv = np.empty((n * (n + 1) // 2, kn))
    lf = np.zeros((n, n, kn))
    ld = np.empty((n, kn))
    acc = np.empty(kn)
    u = np.empty((n, kn))
    wu = np.empty((n, kn))
    q = np.empty(kn)
    rr = np.empty(kn)
    dd = np.empty(kn)
    det = np.empty(nl)
    quad = np.empty(nl)
    dl = np.empty(nl)
    coef_l = np.empty(nl)
    st = np.empty(nl, dtype=np.uint64)
    unif = np.empty((m, nl))
    # the σ² step's per-problem scratch (array of structures, as sweeps lays it out)
    one = np.empty(1, dtype=np.uint64)
    yt1 = np.empty((n, k1))
    a1 = np.empty((n, n))
    s21 = np.empty(k1)
    f1, g1, w1 = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    fty1, h1 = np.empty((n, k1)), np.empty((n, k1))
    chol1, dinv1 = np.zeros((n, n, k1)), np.empty((n, k1))
    z1, rss1 = np.empty(n * k1), np.empty(k1)
    zk, piv, rss = np.empty((n, kn)), np.empty((n, kn)), np.empty(kn)
    lb = np.zeros((n, n, kn))
    st_noise = np.empty(nl, dtype=np.uint64)

    if n == 4:
        _lane_gram4(ph, gram0, gam, spike, span, a)
    else:
        _lane_gram(ph, gram0, gam, spike, span, a)
    for s in range(keys.shape[0]):
        _lane_uniforms(st, keys[s], start, unif)
        _lane_inverses(a, s2, cinv, lf, ld, acc)
        for j in range(m):
            for l in range(nl):
                dl[l] = span if gam[j, l] < 0.5 else -span
            if blank[j]:  # φ_j = 0 in every lane: u = 0, q = r = 0, det = 1, quad = 0
                for l in range(nl):
                    det[l] = 1.0
                    quad[l] = 0.0
            elif n == 4:
                _lane_quadratics4(cinv, phk[j], ytk, u, q, rr)
                _lane_ratio_terms(dl, q, rr, dd, det, quad)
            else:
                _lane_quadratics(cinv, phk[j], ytk, u, q, rr)
                _lane_ratio_terms(dl, q, rr, dd, det, quad)
            moved = False
            for l in range(nl):  # log and exp: libm, one lane at a time
                g_j = gam[j, l]
                diff = -0.5 * (math.log(det[l]) - dl[l] * quad[l])  # other − current
                p1 = _sigmoid(lp[j, l] + (diff if g_j < 0.5 else -diff))
                pr[j, l] = p1
                new = 1.0 if unif[j, l] < p1 else 0.0
                if new != g_j:
                    gam[j, l] = new
                    coef_l[l] = dl[l]
                    nflip[l] += 1
                    moved = True
                else:
                    coef_l[l] = 0.0
            if moved and blank[j]:
                pass  # C⁻¹ −= c u uᵀ with u = 0
            elif moved and n == 4:
                _lane_downdate4(cinv, u, coef_l, dd, wu)
            elif moved:
                _lane_downdate(cinv, u, coef_l, dd, wu)
        if n == 4:
            _lane_gram4(ph, gram0, gam, spike, span, a)
        else:
            _lane_gram(ph, gram0, gam, spike, span, a)
        for l in range(nl):  # ξ for the σ² step, on each lane's own stream
            one[0] = st[l]
            for i in range(n):
                for k in range(k1):
                    zk[i, k * nl + l] = _zig_normal(one)
            st_noise[l] = one[0]
        _lane_noise_rss(cinv, ytk, s2, zk, acc, lb, piv, rss)
        for l in range(nl):  # σ² | ε (or, where B is nearly singular, the pivoted step)
            ok = True
            for i in range(n):
                for k in range(k1):
                    if not piv[i, k * nl + l] > _NOISE_PIVOT_MIN:
                        ok = False
            if ok:
                one[0] = st_noise[l]
                for k in range(k1):
                    x = k * nl + l
                    s2[x] = _zig_inv_gamma(one, a_post, b_rate + 0.5 * rss[x])
                continue
            one[0] = st[l]
            for k in range(k1):
                s21[k] = s2[k * nl + l]
                for i in range(n):
                    yt1[i, k] = ytk[i, k * nl + l]
            for r in range(n):
                for c in range(n):
                    a1[r, c] = a[r, c, l]
            _draw_sigma2_collapsed(one, yt1, a1, s21, a_post, b_rate, f1, g1, w1, fty1, h1,
                                   chol1, dinv1, z1, rss1)
            for k in range(k1):
                s2[k * nl + l] = s21[k]
        if s >= n_warmup:
            for j in range(m):
                for l in range(nl):
                    gs[j, l] += gam[j, l]
                    ps[j, l] += pr[j, l]
    for l in range(nl):  # scatter
        b = start + l
        flips[b] = nflip[l]
        for j in range(m):
            gamma[b, j] = gam[j, l]
            prob[b, j] = pr[j, l]
            gamma_sum[b, j] = gs[j, l]
            prob_sum[b, j] = ps[j, l]
        for k in range(k1):
            sigma2[b, k] = s2[k * nl + l]


# --- B problems: blocks, serially or across threads (two functions: see sweeps) -----------------
@njit(cache=True)
def _lanes_serial(phi, y, logit_prior, gamma, sigma2, spike, slab, a_post, b_rate, keys,
                  n_warmup, prob, gamma_sum, prob_sum, flips, width):
    n_problems = phi.shape[0]
    for bi in range((n_problems + width - 1) // width):
        start = bi * width
        _block(phi, y, logit_prior, gamma, sigma2, spike, slab, a_post, b_rate, keys, n_warmup,
               prob, gamma_sum, prob_sum, flips, start, min(width, n_problems - start))


@njit(cache=True, parallel=True)
def _lanes_parallel(phi, y, logit_prior, gamma, sigma2, spike, slab, a_post, b_rate, keys,
                    n_warmup, prob, gamma_sum, prob_sum, flips, width):
    n_problems = phi.shape[0]
    for bi in prange((n_problems + width - 1) // width):
        start = bi * width
        _block(phi, y, logit_prior, gamma, sigma2, spike, slab, a_post, b_rate, keys, n_warmup,
               prob, gamma_sum, prob_sum, flips, start, min(width, n_problems - start))


def block_width(n_problems: int, lanes: int = LANES) -> int:
    """Lanes per block: ⌈B / ⌈B / lanes⌉⌉, the blocks as equal as they can be."""
    if isinstance(lanes, bool) or not isinstance(lanes, int | np.integer) or lanes < 1:
        raise ValueError(f"lanes must be a positive integer, got {lanes!r}")
    n_blocks = -(-int(n_problems) // int(lanes))
    return max(1, -(-int(n_problems) // max(n_blocks, 1)))


def lanes_run(phi, y, logit_prior, gamma, sigma2, spike, slab, a_post, b_rate, keys, n_warmup,
              prob, gamma_sum, prob_sum, flips, *, lanes: int = LANES,
              parallel: bool | None = None):
    """S = len(keys) collapsed sweeps (σ² through the noise, w integrated out) over B problems,
    in place, in blocks of at most ``lanes`` problems.

    Shapes as in ``sweeps.collapsed_run``: phi (B, M, N), y (B, K1, N), logit_prior, gamma,
    prob, gamma_sum, prob_sum (B, M), sigma2 (B, K1), keys (S,) int64, flips (B,) int64; all
    float64 C-contiguous except keys and flips. ``parallel`` None: numba's threads when
    ``sweeps.runs_in_parallel`` says so. The draws do not depend on ``lanes`` or ``parallel``.
    """
    from skillprior.ssvs.sweeps import runs_in_parallel

    n_problems = phi.shape[0]
    width = block_width(n_problems, lanes)
    if parallel is None:
        parallel = runs_in_parallel(n_problems, keys.shape[0]) and width < n_problems
    run = _lanes_parallel if parallel else _lanes_serial
    run(phi, y, logit_prior, gamma, sigma2, spike, slab, a_post, b_rate, keys, n_warmup, prob,
        gamma_sum, prob_sum, flips, width)


@njit(**_OPTS)
def _single_lane_gram(phi, gamma, spike, slab):
    """One problem (phi (M, N), gamma (M,)) as a block of width 1: its lane Φ (M, N, 1) and the
    marginal matrix A (N, N, 1) of the lane kernel (for the one-problem test entry points)."""
    m, n = phi.shape
    ph = np.empty((m, n, 1))
    gram0 = np.zeros((n, n, 1))
    gam = np.empty((m, 1))
    for jj in range(m):
        gam[jj, 0] = gamma[jj]
        for i in range(n):
            ph[jj, i, 0] = phi[jj, i]
    for jj in range(m):
        for r in range(n):
            for c in range(n):
                gram0[r, c, 0] += ph[jj, r, 0] * ph[jj, c, 0]
    a = np.empty((n, n, 1))
    _lane_gram(ph, gram0, gam, spike, slab - spike, a)
    return ph, a


@njit(**_OPTS)
def lanes_log_odds(phi, y, gamma, sigma2, logit_prior, spike, slab, j):
    """log p(γ_j = 1 | γ_−j, σ², w̃) − log p(γ_j = 0 | ·) for one problem (phi (M, N), y (K1, N)),
    through the lane kernel's inverse and rank-one formula (for tests)."""
    n = phi.shape[1]
    k1 = y.shape[0]
    _, a = _single_lane_gram(phi, gamma, spike, slab)
    s2 = sigma2.copy()
    cinv, lf, ld = np.empty((n * (n + 1) // 2, k1)), np.zeros((n, n, k1)), np.empty((n, k1))
    _lane_inverses(a, s2, cinv, lf, ld, np.empty(k1))
    phk = np.empty((n, k1))
    ytk = np.empty((n, k1))
    for i in range(n):
        for k in range(k1):
            phk[i, k] = phi[j, i]
            ytk[i, k] = y[k, i]
    u, q, rr = np.empty((n, k1)), np.empty(k1), np.empty(k1)
    _lane_quadratics(cinv, phk, ytk, u, q, rr)
    span = slab - spike
    dl = np.array([span if gamma[j] < 0.5 else -span])
    det, quad = np.empty(1), np.empty(1)
    _lane_ratio_terms(dl, q, rr, np.empty(k1), det, quad)
    diff = -0.5 * (math.log(det[0]) - dl[0] * quad[0])
    return logit_prior[j] + (diff if gamma[j] < 0.5 else -diff)


@njit(**_OPTS)
def lanes_sigma2_draws(phi, y, gamma, sigma2, a_post, b_rate, spike, slab, key, count):
    """``count`` independent draws (count, K1) of σ² | γ, w̃ by the lane sweep's σ² step for one
    problem (phi (M, N), y (K1, N)), each from the given sigma2 (for tests); also returns how
    many took the pivoted fallback."""
    n = phi.shape[1]
    k1 = y.shape[0]
    _, a = _single_lane_gram(phi, gamma, spike, slab)
    cinv = np.empty((n * (n + 1) // 2, k1))
    _lane_inverses(a, sigma2.copy(), cinv, np.zeros((n, n, k1)), np.empty((n, k1)),
                   np.empty(k1))
    ytk = np.empty((n, k1))
    for i in range(n):
        for k in range(k1):
            ytk[i, k] = y[k, i]
    out = np.empty((count, k1))
    one = np.empty(1, dtype=np.uint64)
    zk, piv, rss = np.empty((n, k1)), np.empty((n, k1)), np.empty(k1)
    lb, acc = np.zeros((n, n, k1)), np.empty(k1)
    fallbacks = 0
    a1 = np.empty((n, n))
    for r in range(n):
        for c in range(n):
            a1[r, c] = a[r, c, 0]
    for s in range(count):
        _seed(one, key, s)
        start = one[0]
        for i in range(n):
            for k in range(k1):
                zk[i, k] = _zig_normal(one)
        _lane_noise_rss(cinv, ytk, sigma2, zk, acc, lb, piv, rss)
        ok = True
        for i in range(n):
            for k in range(k1):
                if not piv[i, k] > _NOISE_PIVOT_MIN:
                    ok = False
        if ok:
            for k in range(k1):
                out[s, k] = _zig_inv_gamma(one, a_post, b_rate + 0.5 * rss[k])
            continue
        fallbacks += 1
        one[0] = start
        out[s] = sigma2
        _draw_sigma2_collapsed(one, np.ascontiguousarray(y.T), a1, out[s], a_post, b_rate,
                               np.empty((n, n)), np.empty((n, n)), np.empty((n, n)),
                               np.empty((n, k1)), np.empty((n, k1)), np.zeros((n, n, k1)),
                               np.empty((n, k1)), np.empty(n * k1), np.empty(k1))
    return out, fallbacks

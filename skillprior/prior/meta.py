"""The meta-level prior: p(γ_j = 1) = σ(ϕ_jᵀθ), a logistic regression on meta features.

ϕ_j ∈ R^H are the meta features of feature j (paper Sec. III-B: H = 8, the last one the bias
ϕ_8 = 1, so there is no separate intercept). θ is fitted on earlier skills' labelled features by
IRLS (:mod:`skillprior.prior.irls`) with a small ridge, so separable labels still give a finite θ.

Calibration (an option, not the paper's): the paper's training set is balanced (half the pool's
positives and as many negatives, ȳ = ½) while the pool's relevant fraction c is ~10 %, so σ(ϕᵀθ)
is the relevance odds of the balanced sample, not of the pool. ``fit(..., population_rate=c)``
applies the case-control (prior) correction of King & Zeng (2001, "Logistic regression in rare
events data", eq. 7; Prentice & Pyke 1979): logit p = ϕᵀθ + log(c/(1−c)) − log(ȳ/(1−ȳ)), the
slopes untouched. The offset is the buffer ``offset`` (0 without the option: the paper's prior,
bit for bit).
"""

from __future__ import annotations

import math
import numbers
import warnings

import torch
from torch import Tensor, nn

from skillprior.prior._checks import DTYPE, as_labels, as_meta
from skillprior.prior.irls import irls_logistic

N_META = 8
"""Number of meta features in the paper (ϕ_1..ϕ_7 and the bias ϕ_8 = 1)."""

PROB_EPS = 1e-6
"""Probabilities are clamped to [PROB_EPS, 1 − PROB_EPS]: |log-odds| ≤ log((1−ε)/ε) ≈ 13.8."""

DEFAULT_RIDGE = 1e-2
"""Default L2 penalty ½·ridge·‖θ‖² (sklearn's C = 1/ridge = 100); see :meth:`MetaPrior.fit`."""

CALIBRATIONS = ("none", "base_rate")
"""The meta prior's calibrations: ``none`` (the paper's) | ``base_rate`` (the case-control
correction to the pool's relevant fraction, :func:`case_control_offset`)."""


def _is_real(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _check_rate(p, name: str) -> float:
    if not _is_real(p) or not (math.isfinite(p) and 0.0 < p < 1.0):
        raise ValueError(f"{name}: expected a probability strictly inside (0, 1), got {p!r}")
    return float(p)


def case_control_offset(population_rate: float, sample_rate: float) -> float:
    """log(c/(1−c)) − log(ȳ/(1−ȳ)): the logit shift taking a logistic fit on a sample with
    positive fraction ``sample_rate`` ȳ to a population with positive fraction
    ``population_rate`` c (King & Zeng 2001, eq. 7). Both strictly inside (0, 1)."""
    c = _check_rate(population_rate, "population_rate")
    ybar = _check_rate(sample_rate, "sample_rate")
    if c == ybar:
        return 0.0
    return math.log(c / (1.0 - c)) - math.log(ybar / (1.0 - ybar))


class IRLSConvergenceWarning(UserWarning):
    """IRLS stopped at ``max_iter`` before its tolerance was met."""


class MetaPrior(nn.Module):
    """Logistic-regression prior over feature relevance, θ ∈ R^H in float64.

    Buffers (all in ``state_dict``): ``theta`` (H,), ``offset`` () float64 (the calibration's
    logit shift, 0 for the paper's prior), ``ridge`` (), ``n_iter`` () int64, ``converged`` ()
    bool, ``fitted`` () bool. A fresh module must be fitted, given ``theta``, or loaded from a
    state dict before use; evaluating an unfitted one raises ``RuntimeError``. A state saved
    before ``offset`` existed loads with offset 0 (it was uncalibrated).
    """

    theta: Tensor
    offset: Tensor
    ridge: Tensor
    n_iter: Tensor
    converged: Tensor
    fitted: Tensor

    def __init__(self, n_meta: int = N_META, theta: Tensor | None = None) -> None:
        super().__init__()
        if isinstance(n_meta, bool) or not isinstance(n_meta, numbers.Integral) or n_meta < 1:
            raise ValueError(f"n_meta: expected a positive int, got {n_meta!r}")
        n_meta = int(n_meta)
        self.n_meta = n_meta
        self.register_buffer("theta", torch.zeros(n_meta, dtype=DTYPE))
        self.register_buffer("offset", torch.tensor(0.0, dtype=DTYPE))
        self.register_buffer("ridge", torch.tensor(float("nan"), dtype=DTYPE))
        self.register_buffer("n_iter", torch.tensor(0, dtype=torch.int64))
        self.register_buffer("converged", torch.tensor(False))
        self.register_buffer("fitted", torch.tensor(False))
        if theta is not None:
            t = as_meta(theta, "theta", n_meta, min_dim=1)
            if t.dim() != 1:
                raise ValueError(f"theta: expected shape ({n_meta},), got {tuple(t.shape)}")
            self.theta.copy_(t)
            self.fitted.fill_(True)

    def fit(
        self,
        meta_features: Tensor,
        labels: Tensor,
        ridge: float = DEFAULT_RIDGE,
        max_iter: int = 100,
        tol: float = 1e-8,
        population_rate: float | None = None,
    ) -> MetaPrior:
        """Fit θ by IRLS on ``meta_features`` (n, H) and ``labels`` (n,) (bool or 0/1).

        ``population_rate`` c (None: the paper's, offset 0): the relevant fraction of the
        population the labels were sampled from; the logits are then shifted by
        :func:`case_control_offset` (c, ȳ) with ȳ the labels' mean (module docstring).

        Maximises Σ log Bern(y_i | σ(ϕ_iᵀθ)) − ½·ridge·‖θ‖² (all H coefficients penalised,
        the bias included). The default ridge 1e-2 is negligible next to the curvature of even a
        few dozen samples (each adds up to ¼·ϕϕᵀ) but makes the problem strictly convex, so
        separable labels converge to a finite θ with ½·ridge·‖θ‖² ≤ n·log 2. ``ridge=0`` is plain
        maximum likelihood: no finite optimum for separable labels (warns after ``max_iter``),
        ``RuntimeError`` if the Hessian is singular.
        Warns :class:`IRLSConvergenceWarning` if ``max_iter`` is reached; raises ``ValueError``
        on bad input, labels all 1 or all 0 included (as :meth:`UniformPrior.from_labels`: with
        one class the fit says nothing about the meta features, only that every feature is, or
        none is, relevant). Records ``n_iter`` and ``converged``; returns ``self``.
        """
        x = as_meta(meta_features, "meta_features", self.n_meta, min_dim=2)
        if x.dim() != 2:
            raise ValueError(
                f"meta_features: expected shape (n, {self.n_meta}), got {tuple(x.shape)}"
            )
        y = as_labels(labels, "labels", n=x.shape[0])
        n_pos = int(y.sum().item())
        if n_pos in (0, y.numel()):
            raise ValueError(
                f"labels: all {int(y[0].item())}s ({y.numel()} features), so the fit cannot "
                "tell relevant from irrelevant features; the training set needs both"
            )
        if not _is_real(ridge) or not (math.isfinite(ridge) and ridge >= 0):
            raise ValueError(f"ridge: expected a finite number ≥ 0, got {ridge!r}")
        if isinstance(max_iter, bool) or not isinstance(max_iter, numbers.Integral) or max_iter < 1:
            raise ValueError(f"max_iter: expected a positive int, got {max_iter!r}")
        if not _is_real(tol) or not (math.isfinite(tol) and tol > 0):
            raise ValueError(f"tol: expected a finite number > 0, got {tol!r}")
        offset = 0.0 if population_rate is None else case_control_offset(
            population_rate, n_pos / y.numel())

        res = irls_logistic(x, y, float(ridge), max_iter=int(max_iter), tol=float(tol))
        with torch.no_grad():
            self.theta.copy_(res.theta)
            self.offset.fill_(offset)
            self.ridge.fill_(float(ridge))
            self.n_iter.fill_(res.n_iter)
            self.converged.fill_(res.converged)
            self.fitted.fill_(True)
        if not res.converged:
            warnings.warn(
                f"MetaPrior.fit: IRLS did not converge in max_iter={max_iter} iterations "
                f"(last Newton step {res.step:.3g}, tol={tol:g}, ridge={ridge:g}); "
                "raise max_iter or ridge",
                IRLSConvergenceWarning,
                stacklevel=2,
            )
        return self

    def _require_fitted(self) -> None:
        if not bool(self.fitted):
            raise RuntimeError("MetaPrior: not fitted; call fit(), pass theta, or load a state")

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        key = prefix + "offset"
        if key not in state_dict and prefix + "theta" in state_dict:  # saved before the option
            state_dict[key] = torch.zeros((), dtype=DTYPE)
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def logits(self, meta: Tensor) -> Tensor:
        """ϕᵀθ + offset for meta features ``meta`` (..., H) → (...,), unclamped."""
        self._require_fitted()
        x = as_meta(meta, "meta", self.n_meta, min_dim=1)
        out = x.to(self.theta.dtype) @ self.theta
        if bool(self.offset != 0):  # the paper's prior: σ(ϕᵀθ) exactly, no addition
            out = out + self.offset
        return out

    def forward(self, meta: Tensor) -> Tensor:
        """p(γ=1) = σ(ϕᵀθ + offset) for ``meta`` (..., H) → (...,), clamped to
        [PROB_EPS, 1 − PROB_EPS]."""
        return torch.sigmoid(self.logits(meta)).clamp(PROB_EPS, 1.0 - PROB_EPS)

    def skill_prior(self, meta: Tensor) -> Tensor:
        """Prior of a whole skill: the mean over demos of the per-demo priors.

        meta: (..., N_demos, M, H) → (..., M), each entry in [PROB_EPS, 1 − PROB_EPS].
        """
        x = as_meta(meta, "meta", self.n_meta, min_dim=3)
        return self(x).mean(dim=-2)

    def extra_repr(self) -> str:
        cal = f", offset={float(self.offset):.4g}" if bool(self.offset != 0) else ""
        return f"n_meta={self.n_meta}, fitted={bool(self.fitted)}{cal}"

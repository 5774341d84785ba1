"""Input checks and the scaling across demos that precedes feature selection.

Both Φ (M, N) and W̃ (N, K+1) of one skill component are centred across the N demos (the means
are the skill's intercept, so no constant feature is needed) and then divided by scales chosen by
``scaling``. The paper says only that both "were normalized across the N training samples".

The rule (``scaling="physical"``, the default), fixed before any power benchmark was run:

    **Φ and W̃ of one skill component are expressed in one common unit u, the standard deviation
    across the demos of the goal offset w̃_0** (population std; if w̃_0 does not vary, the RMS
    of the other columns' standard deviations; if nothing varies, u = 1).

Why:

1. *The weights keep their physical meaning.* The model's weights are ratios (metres of shape
   parameter per metre of feature); dividing Φ and W̃ by the same number leaves every w_jk
   unchanged. So the paper's hyperparameters read as its text reads them: a feature that moves
   the goal one-for-one (the simulated rules' coefficients are ±1, "goal = part top + offset")
   has w_j0 = 1, what the slab N(0, š² = 50 · 0.15²), std ≈ 1.06, is built for, and a feature
   that moves it by less than 0.15 per unit is what the spike N(0, 0.15²) calls irrelevant.
   Standardising each row and column (``"column"``) turns a one-for-one weight into
   std(φ_j)/std(w̃_k): for a goal that sums three equal features, 0.58; in a shape column that
   varies by a few millimetres, anything.
2. *The noise prior keeps the paper's meaning for the goal.* The common unit fixes what
   σ_k² ~ Inv-Gamma(a = 5, b = 5) (mean 1.25 u²) says. In metres (``"raw"``) it would say the
   residual is about 1 m: the likelihood would then be flat and no posterior could move. With
   u = std(w̃_0) the goal column is normalised exactly as "normalized across the N training
   samples" reads (unit variance), as before; the shape columns keep their size relative to the
   goal instead of each being blown up to unit variance (a 2 mm wobble column no longer weighs
   as much as a 10 cm goal shift).
3. *The features keep their relative sizes.* A feature that barely varies across the demos
   cannot claim a slab-sized share of the goal's variation; standardised, a 1 mm jitter looks
   like any other feature.
4. *Nothing is read off labels*: u comes from the demonstrations' own w̃_0, the same for every
   feature, and the rule is invariant to the units of the inputs (metres or centimetres give the
   same posteriors) and to shifting any row or column.

Options, reported beside the default by ``scripts/bench_power.py``:

- ``"column"``: each row of Φ and each column of W̃ to unit variance (the project's previous
  default, one reading of the paper's sentence).
- ``"component"``: each row of Φ to unit variance, W̃ divided by one scale per component (u as
  above) instead of one per column.
- ``"raw"``: centred only, in the inputs' own units (metres in this project).
- ``"centimetre"``: centred, metre-valued inputs expressed in centimetres (the paper's reporting
  unit), so that σ_k ≈ 1 cm, a teacher's repeatability; weights physical as under
  ``"physical"``. **Added after the first power measurement** (which showed that with
  u = std(w̃_0) the prior σ_k² ≈ 1.25 u² claims a residual as large as the goal's whole spread,
  and caps recall at N = 15): an option to report, not the default, since it was not fixed
  before seeing a result.

In every mode a feature that is constant across the demos (std ≤ 1e-9·(1 + |mean|), or below a
given ``min_feature_std``) carries no information: its scaled row is zero, so its posterior equals
its prior; it is flagged ``constant`` and never selected. A W̃ column that is constant stays
zero after centring, whatever its scale, so no division by zero can happen. Standard deviations
are computed scale-invariantly (values divided by their largest magnitude first), so inputs
of any magnitude (``phi * 1e200``) give the same scaled problem; where ``"physical"`` or
``"component"`` would put Φ and W̃ more than 1e50 units apart (they cannot share a unit: e.g.
``phi * 1e200`` with w̃ unchanged), a ``ValueError`` naming the argument says so instead of
overflowing in the sampler.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

CONSTANT_RTOL = 1e-9
SCALINGS = ("physical", "column", "component", "raw", "centimetre")
DEFAULT_SCALING = "physical"
CENTIMETRE = 0.01
"""Metres per centimetre: ``"centimetre"`` assumes metre-valued inputs, as this project's."""
MAX_SCALED = 1e50
"""Largest magnitude a scaled value may have: its squares and Gram sums stay far from overflow."""


@dataclass(frozen=True)
class Standardised:
    """Scaled problem with its leading batch dimensions flattened into B.

    phi (B, M, N), w_target (B, N, K1), prior (B, M); the raw-scale statistics phi_mean (B, M),
    w_mean (B, K1) and the scales each row of Φ and column of W̃ was divided by, phi_std (B, M)
    and w_std (B, K1) (under ``"physical"`` all equal to the unit u); the ``constant`` mask
    (B, M), the ``scaling`` used and the original batch shape.
    """

    phi: torch.Tensor
    w_target: torch.Tensor
    prior: torch.Tensor
    phi_mean: torch.Tensor
    phi_std: torch.Tensor
    w_mean: torch.Tensor
    w_std: torch.Tensor
    constant: torch.Tensor
    batch_shape: tuple
    scaling: str = DEFAULT_SCALING


def as_float64(x, name: str) -> torch.Tensor:
    """A float64 tensor from a tensor, numpy array or nested list; ValueError naming ``name``."""
    if isinstance(x, torch.Tensor):
        t = x.detach()
    else:
        try:
            t = torch.from_numpy(np.array(x, dtype=np.float64))  # a writable copy
        except (TypeError, ValueError) as err:
            raise ValueError(f"{name} must be a numeric array, got {type(x).__name__}") from err
    if not (t.is_floating_point() or t.dtype in (torch.int32, torch.int64, torch.bool)):
        raise ValueError(f"{name} must be a real-valued array, got dtype {t.dtype}")
    t = t.to(torch.float64).cpu()
    if not bool(torch.isfinite(t).all()):
        raise ValueError(f"{name} contains NaN or inf")
    return t


def check_problem(phi, w_target, prior):
    """Validate shapes and values; returns float64 tensors (phi, w_target, prior)."""
    phi = as_float64(phi, "phi")
    w_target = as_float64(w_target, "w_target")
    prior = as_float64(prior, "prior")
    if phi.dim() < 2:
        raise ValueError(f"phi must be (..., M, N) features × demos, got shape {tuple(phi.shape)}")
    if w_target.dim() < 2:
        raise ValueError(f"w_target must be (..., N, K+1), got shape {tuple(w_target.shape)}")
    *batch, n_features, n_demos = phi.shape
    if w_target.shape[-2] != n_demos:
        raise ValueError(
            f"w_target has {w_target.shape[-2]} demos (shape {tuple(w_target.shape)}) but phi has "
            f"{n_demos} (shape {tuple(phi.shape)}); phi is (..., M, N), w_target (..., N, K+1)"
        )
    if tuple(w_target.shape[:-2]) != tuple(batch):
        raise ValueError(f"w_target's batch dims {tuple(w_target.shape[:-2])} differ from phi's "
                         f"{tuple(batch)}")
    if tuple(prior.shape) != (*batch, n_features):
        raise ValueError(f"prior must have shape {(*batch, n_features)} (..., M), got "
                         f"{tuple(prior.shape)}")
    if n_demos < 2:
        raise ValueError(f"phi has N = {n_demos} demos; feature selection needs N >= 2")
    if n_features < 1 or w_target.shape[-1] < 1:
        raise ValueError("phi needs at least one feature and w_target one shape parameter")
    if not bool(((prior > 0) & (prior < 1)).all()):
        bad = prior[(prior <= 0) | (prior >= 1)]
        raise ValueError(f"prior must lie strictly inside (0, 1); got values such as "
                         f"{float(bad.flatten()[0])}")
    return phi, w_target, prior


def check_scaling(scaling) -> str:
    """``scaling`` if it is one of :data:`SCALINGS`, else a ValueError naming it."""
    if scaling not in SCALINGS:
        raise ValueError(f"scaling must be one of {list(SCALINGS)}, got {scaling!r}")
    return scaling


def mean_std(x: torch.Tensor, dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and population std along ``dim``, scale-invariantly (no overflow for huge values).

    The values are divided by their largest magnitude along ``dim`` before squaring, and the
    results multiplied back: mean_std(x · 1e200) = 1e200 · mean_std(x) in floating point.
    """
    if x.numel() == 0:  # no problems (or nothing along dim): zeros of the reduced shape
        shape = x.shape[:dim % x.dim()] + x.shape[dim % x.dim() + 1:]
        return x.new_zeros(shape), x.new_zeros(shape)
    big = x.abs().amax(dim, keepdim=True)
    big = torch.where(big > 0, big, torch.ones_like(big))
    mean = (x / big).mean(dim, keepdim=True) * big
    centred = x - mean
    spread = centred.abs().amax(dim, keepdim=True)
    spread = torch.where(spread > 0, spread, torch.ones_like(spread))
    std = (centred / spread).std(dim, correction=0, keepdim=True) * spread
    return mean.squeeze(dim), std.squeeze(dim)


def goal_unit(w_mean: torch.Tensor, w_std: torch.Tensor) -> torch.Tensor:
    """The common unit u (B,) of ``"physical"``: std of w̃_0, else RMS std of the varying other
    columns, else 1 (from the per-column statistics w_mean, w_std (B, K1))."""
    varies = w_std > CONSTANT_RTOL * (1.0 + w_mean.abs())
    # RMS of the varying columns, scale-invariantly (divide by the largest std first)
    top = torch.where(varies, w_std, torch.zeros_like(w_std)).amax(-1)
    safe_top = torch.where(top > 0, top, torch.ones_like(top))
    ratio = torch.where(varies, w_std / safe_top[:, None], torch.zeros_like(w_std))
    count = varies.sum(-1).clamp(min=1)
    rms = safe_top * torch.sqrt((ratio**2).sum(-1) / count)
    fallback = torch.where(varies.any(-1), rms, torch.ones_like(rms))
    return torch.where(varies[:, 0], w_std[:, 0], fallback)


def standardise(phi, w_target, prior, min_feature_std: float = 0.0,
                scaling: str = DEFAULT_SCALING) -> Standardised:
    """Check the inputs, centre and scale them across demos, and flatten the batch dims.

    ``scaling``: one of :data:`SCALINGS` (module docstring; default ``"physical"``: Φ and W̃ in
    one common unit, the std of the goal offset w̃_0).
    ``min_feature_std`` (in the features' own units, default 0): features varying less than this
    across the demos are treated as constant too, e.g. 1e-3 for metre-valued features whose
    sub-millimetre variation is noise (a rigid grasp); standardised, such a feature would look
    like any other and its regression weight would be huge.
    """
    if (not isinstance(min_feature_std, int | float) or isinstance(min_feature_std, bool)
            or not min_feature_std >= 0):
        raise ValueError(f"min_feature_std must be a number >= 0, got {min_feature_std!r}")
    check_scaling(scaling)
    phi, w_target, prior = check_problem(phi, w_target, prior)
    batch_shape = tuple(phi.shape[:-2])
    n_features, n_demos = phi.shape[-2:]
    phi = phi.reshape(-1, n_features, n_demos)
    w_target = w_target.reshape(-1, n_demos, w_target.shape[-1])
    prior = prior.reshape(-1, n_features)

    phi_mean, phi_sd = mean_std(phi, -1)
    constant = (phi_sd <= CONSTANT_RTOL * (1.0 + phi_mean.abs())) | (phi_sd < min_feature_std)
    w_mean, w_sd = mean_std(w_target, -2)
    w_const = w_sd <= CONSTANT_RTOL * (1.0 + w_mean.abs())
    ones_phi, ones_w = torch.ones_like(phi_sd), torch.ones_like(w_sd)
    row_scale = torch.where(constant, ones_phi, phi_sd)
    col_scale = torch.where(w_const, ones_w, w_sd)
    if scaling in ("physical", "component"):
        unit = goal_unit(w_mean, w_sd)
        col_scale = unit[:, None].expand_as(w_sd).clone()
        if scaling == "physical":
            row_scale = unit[:, None].expand_as(phi_sd).clone()
    elif scaling == "raw":
        row_scale, col_scale = ones_phi, ones_w
    elif scaling == "centimetre":
        row_scale, col_scale = ones_phi * CENTIMETRE, ones_w * CENTIMETRE

    phi_n = (phi - phi_mean[..., None]) / row_scale[..., None]
    phi_n = torch.where(constant[..., None], torch.zeros_like(phi_n), phi_n)
    w_n = (w_target - w_mean[:, None, :]) / col_scale[:, None, :]
    for name, value in (("phi", phi_n), ("w_target", w_n)):
        biggest = float(value.abs().max()) if value.numel() else 0.0
        if not biggest <= MAX_SCALED:
            raise ValueError(
                f"{name} varies across the demos by {biggest:.3g} units after scaling={scaling!r} "
                f"(more than {MAX_SCALED:.0e}), too large to sample: under 'physical' phi and "
                f"w_target must be in the same units (e.g. metres); or use scaling='column'")
    return Standardised(phi_n.contiguous(), w_n.contiguous(), prior.contiguous(), phi_mean,
                        row_scale, w_mean, col_scale, constant, batch_shape, scaling)

"""The regression on the selected features (:func:`regress`), as SSVS's final fit does, and
the features that vary across the demos (:func:`varying`).
"""

from __future__ import annotations

import numpy as np
import torch

from skillprior.learn.task_skills import one_torch_thread
from skillprior.ssvs.preprocess import CONSTANT_RTOL, standardise


def varying(phi, min_std: float = 0.0) -> np.ndarray:
    """(..., M) bool: features whose std across the demos (phi (..., M, N)) exceeds ``min_std``
    (in the features' unit, m) — and the sampler's relative constant test."""
    phi = np.asarray(phi, float)
    std, mean = phi.std(axis=-1), phi.mean(axis=-1)
    return (std > CONSTANT_RTOL * (1.0 + np.abs(mean))) & (std > min_std)


def regress(phi, w_target, selected, min_std: float = 0.0, rtol: float | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """Least squares (minimum norm) of W̃ on the selected features, as SSVS's final fit does.

    phi (..., M, N), w_target (..., N, K+1), selected (..., M) bool → raw-scale weights
    (..., M, K+1) (zero where not selected or constant across the demos) and intercepts
    (..., K+1), so that w̃ ≈ intercept + Σ_j weights_j φ_j. Both are standardised across the
    demos first (:func:`skillprior.ssvs.preprocess.standardise`), so the minimum-norm solution
    of an under-determined fit (e.g. all features, M > N) does not depend on the features' units.

    ``min_std`` > 0 also leaves out selected features that vary by less than that across the
    demos (:func:`varying`): standardising a feature that moves by 0.1 mm (point-cloud noise
    on a rigid grasp) blows it up to unit variance, and with N = 5 demos its weight then fits
    the residual noise and extrapolates by metres in a scene where it differs.

    ``rtol``: the pseudo-inverse drops singular values of the standardised design below
    ``rtol`` × the largest (truncated-SVD least squares). With k = N − 1 selected features the
    plain least squares interpolates the N demos exactly, and two nearly collinear features then
    get huge opposite weights (measured: a 120 m goal error in one pour trial); ``rtol=0.01``
    removes those directions. ``None``: torch's default (machine precision).

    With ``min_std=0, rtol=None`` this is exactly the regression :func:`select_features` ends
    with.
    """
    sel = np.asarray(selected, bool)
    if min_std > 0:
        sel = sel & varying(phi, min_std)
    with one_torch_thread():
        return _regress(np.asarray(phi, float), w_target, sel, rtol)


def _regress(phi, w_target, sel, rtol=None):
    prob = standardise(phi, w_target, np.full(sel.shape, 0.5), scaling="column")
    s = torch.as_tensor(sel.reshape(-1, sel.shape[-1])) & ~prob.constant
    design = (prob.phi * s[..., None]).transpose(-1, -2)  # (B, N, M)
    pinv = torch.linalg.pinv(design) if rtol is None else torch.linalg.pinv(design, rtol=rtol)
    beta = pinv @ prob.w_target
    weights = beta * prob.w_std[:, None, :] / prob.phi_std[:, :, None] * s[..., None]
    intercept = prob.w_mean - torch.einsum("bm,bmk->bk", prob.phi_mean, weights)
    shape = prob.batch_shape
    return (weights.reshape(*shape, *weights.shape[-2:]).numpy(),
            intercept.reshape(*shape, intercept.shape[-1]).numpy())

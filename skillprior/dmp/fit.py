"""Target shape parameters ``w̃`` of demonstrations (paper, Section IV-B).

``w̃`` are the shape parameters the DMP would need to reproduce one demonstration with a single
constant feature ``φ = 1``. From the demonstration's time stamps ``t`` (duration
``τ = t[-1] - t[0]``, any start, any rate) and positions ``y`` we get velocities and
accelerations by finite differences, the forcing term the DMP would need,

    F(s) = (τ² ÿ + α_z τ ẏ) / (α_z β_z) + (y - y0),        s = (t - t[0]) / τ,

and fit ``F ≈ B(s) @ w̃`` on the K + 1 basis functions (:func:`skillprior.dmp.forcing_basis`) by
linear least squares, each sample weighted by its share of the movement's time (trapezoid rule),
so the fit does not depend on the recording rate. By default ``w̃_0`` is pinned to the
demonstration's displacement ``y[-1] - y[0]`` and only the K Gaussian weights are fitted
(``pin_offset``): the DMP's steady state ``y0 + w̃_0`` is then exactly where the demonstration
ended, which is what the paper's goal prediction reads off ``w_j0``. Fitted freely, ``w̃_0``
trades off against the late Gaussians (``ψ_0 ≈ 1`` and ``x ≈ 0.02-0.05`` are nearly collinear
near the end): the reproduction over ``[0, τ]`` improves by under 1 mm for K = 4, but the DMP
then settles 1-8 cm away from the demonstration's end.

Finite differences are second order everywhere, with non-uniform spacing: central in the
interior and one-sided three-point stencils at the two ends (as ``numpy.gradient`` with
``edge_order=2``); accelerations are the derivative of the velocities. So the end samples need no
padding and carry no first-order bias, and a demonstration that starts and ends at rest gets
(nearly) zero velocity there.
"""

from collections.abc import Sequence

import torch
from torch import Tensor

from skillprior.dmp.basis import forcing_basis
from skillprior.dmp.canonical import normalized_time
from skillprior.dmp.constants import DMPConstants, check_constants


def gradient(f: Tensor, t: Tensor) -> Tensor:
    """Second-order derivative estimate ``df/dt`` along the time axis.

    Args:
        f: values (..., T, D).
        t: strictly increasing time stamps (..., T), broadcastable with ``f``'s leading dims;
            T >= 3.

    Returns:
        (..., T, D).
    """
    h = (t[..., 1:] - t[..., :-1]).unsqueeze(-1)  # (..., T-1, 1)
    h1, h2 = h[..., :-1, :], h[..., 1:, :]
    fm, f0, fp = f[..., :-2, :], f[..., 1:-1, :], f[..., 2:, :]
    inner = (h1**2 * fp - h2**2 * fm + (h2**2 - h1**2) * f0) / (h1 * h2 * (h1 + h2))
    a1, a2 = h[..., :1, :], h[..., 1:2, :]
    first = (
        -(2 * a1 + a2) / (a1 * (a1 + a2)) * f[..., :1, :]
        + (a1 + a2) / (a1 * a2) * f[..., 1:2, :]
        - a1 / (a2 * (a1 + a2)) * f[..., 2:3, :]
    )
    b1, b2 = h[..., -2:-1, :], h[..., -1:, :]
    last = (
        b2 / (b1 * (b1 + b2)) * f[..., -3:-2, :]
        - (b1 + b2) / (b1 * b2) * f[..., -2:-1, :]
        + (2 * b2 + b1) / (b2 * (b1 + b2)) * f[..., -1:, :]
    )
    batch = torch.broadcast_shapes(inner.shape[:-2], first.shape[:-2])
    parts = [p.expand(*batch, *p.shape[-2:]) for p in (first, inner, last)]
    return torch.cat(parts, dim=-2)


def trapezoid_weights(s: Tensor) -> Tensor:
    """Trapezoid-rule quadrature weights (..., T) of sample points s (..., T); they sum to span."""
    d = s[..., 1:] - s[..., :-1]
    zero = torch.zeros_like(s[..., :1])
    return 0.5 * (torch.cat([d, zero], -1) + torch.cat([zero, d], -1))


def forcing_targets(
    t, y, constants: DMPConstants | None = None, dtype: torch.dtype = torch.float64
) -> tuple[Tensor, Tensor]:
    """Normalised time and the forcing term a demonstration needs (divided by ``α_z β_z``).

    Args:
        t: time stamps (..., T), strictly increasing; leading dims broadcast with ``y``'s.
        y: positions (..., T, D).

    Returns:
        ``s`` (..., T) in [0, 1] and ``F`` (..., T, D) with ``F ≈ forcing_basis(s) @ w̃``.
    """
    c = DMPConstants() if constants is None else check_constants(constants)
    t, y = _check_demo(t, y, c, dtype)
    return _forcing(t, y, c)


def _forcing(t: Tensor, y: Tensor, c: DMPConstants) -> tuple[Tensor, Tensor]:
    tau = (t[..., -1] - t[..., 0]).unsqueeze(-1).unsqueeze(-1)
    yd = gradient(y, t)
    ydd = gradient(yd, t)
    forcing = (tau**2 * ydd + c.alpha_z * tau * yd) / (c.alpha_z * c.beta_z) + (y - y[..., :1, :])
    return normalized_time(t), forcing


def fit_shape_parameters(
    t,
    y,
    constants: DMPConstants | None = None,
    pin_offset: bool = True,
    reg: float = 0.0,
    dtype: torch.dtype = torch.float64,
) -> Tensor:
    """Target shape parameters ``w̃`` of demonstrations, batched over leading dims.

    Args:
        t: time stamps (..., T) (seconds, any start; strictly increasing; T >= max(3, K + 1)).
            Leading dims broadcast with ``y``'s, so one (T,) clock can serve a batch.
        y: positions (..., T, D) of D components.
        constants: :class:`DMPConstants` (default: the defaults, K = 4).
        pin_offset: fix ``w̃_0 = y[-1] - y[0]`` (the demonstration's displacement) and fit only
            the K Gaussian weights, so that the DMP settles exactly where the demonstration ends
            (its steady state is ``y0 + w̃_0``). ``False`` fits all K + 1 weights freely; that
            reproduces ``[0, τ]`` a little better but ``w̃_0`` then trades off against the late
            Gaussians and the DMP can settle centimetres away from the demonstration's end.
        reg: ridge penalty ``reg * ||w||²`` on the fitted weights, added to the time-weighted
            least squares (whose weights sum to 1); >= 0.
        dtype: floating dtype of the computation and the result (float64 by default).

    Returns:
        ``w̃`` (..., D, K + 1): index 0 is the ``ψ_0`` weight (the offset the DMP settles to),
        1..K the Gaussians'. ``rollout(w̃, y[..., 0, :], t[..., -1] - t[..., 0], ...)``
        reproduces the demonstration.
    """
    c = DMPConstants() if constants is None else check_constants(constants)
    if not isinstance(pin_offset, bool):
        raise ValueError(f"pin_offset: must be a bool, got {pin_offset!r}")
    if isinstance(reg, bool) or not isinstance(reg, int | float) or not reg >= 0.0:
        raise ValueError(f"reg: must be a number >= 0, got {reg!r}")
    t, y = _check_demo(t, y, c, dtype)
    s, forcing = _forcing(t, y, c)
    basis = forcing_basis(s, c)  # (..., T, K+1)
    if pin_offset:
        offset = (y[..., -1, :] - y[..., 0, :]).unsqueeze(-2)  # (..., 1, D)
        forcing = forcing - basis[..., :1] * offset
        basis = basis[..., 1:]
    sw = trapezoid_weights(s).sqrt().unsqueeze(-1)
    design = sw * basis
    target = sw * forcing
    if reg > 0.0:
        n_fit = design.shape[-1]
        eye = (reg**0.5) * torch.eye(n_fit, dtype=design.dtype)
        design = torch.cat([design, eye.expand(*design.shape[:-2], -1, -1)], dim=-2)
        target = torch.cat(
            [target, target.new_zeros(*target.shape[:-2], n_fit, target.shape[-1])], -2
        )
    driver = "gelsd" if design.device.type == "cpu" else None  # SVD-based; CUDA has only gels
    sol = torch.linalg.lstsq(design, target, driver=driver).solution  # (..., n_fit, D)
    if pin_offset:
        sol = torch.cat([offset, sol], dim=-2)
    return sol.transpose(-1, -2)


def fit_demonstrations(
    ts: Sequence,
    ys: Sequence,
    constants: DMPConstants | None = None,
    pin_offset: bool = True,
    reg: float = 0.0,
    dtype: torch.dtype = torch.float64,
) -> Tensor:
    """Target shape parameters of N demonstrations of different lengths: → (N, D, K + 1).

    Args:
        ts: N time stamp vectors, the i-th (T_i,).
        ys: N position arrays, the i-th (T_i, D) (same D for all).
        constants: as in :func:`fit_shape_parameters`.
        pin_offset: as in :func:`fit_shape_parameters`.
        reg: as in :func:`fit_shape_parameters`.
        dtype: as in :func:`fit_shape_parameters`.
    """
    if isinstance(ts, Tensor | str) or not isinstance(ts, Sequence):
        raise ValueError("ts: expected a sequence (list) of (T_i,) time stamp vectors")
    if isinstance(ys, Tensor | str) or not isinstance(ys, Sequence):
        raise ValueError("ys: expected a sequence (list) of (T_i, D) position arrays")
    if len(ts) != len(ys):
        raise ValueError(f"ys: has {len(ys)} demonstrations but ts has {len(ts)}")
    if len(ts) == 0:
        raise ValueError("ts: no demonstrations given")
    out = []
    for i, (t, y) in enumerate(zip(ts, ys, strict=True)):
        try:
            tt = _as_real(t, f"ts[{i}]", dtype)
            yy = _as_real(y, f"ys[{i}]", dtype)
            if tt.dim() != 1:
                raise ValueError(f"ts[{i}]: expected shape (T,), got {tuple(tt.shape)}")
            if yy.dim() != 2:
                raise ValueError(f"ys[{i}]: expected shape (T, D), got {tuple(yy.shape)}")
            if out and yy.shape[-1] != out[0].shape[0]:
                raise ValueError(
                    f"ys[{i}]: has D = {yy.shape[-1]} components, ys[0] has {out[0].shape[0]}"
                )
            out.append(fit_shape_parameters(tt, yy, constants, pin_offset, reg, dtype))
        except ValueError as err:
            msg = str(err)
            for name, idx in (("t:", f"ts[{i}]:"), ("y:", f"ys[{i}]:")):
                if msg.startswith(name):
                    msg = idx + msg[len(name) :]
            raise ValueError(msg) from None
    return torch.stack(out)


def _as_real(x, name: str, dtype: torch.dtype) -> Tensor:
    try:
        v = torch.as_tensor(x)
    except (TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"{name}: cannot be read as a tensor ({err})") from err
    if v.dtype == torch.bool or v.is_complex():
        raise ValueError(f"{name}: expected real numbers, got dtype {v.dtype}")
    if not dtype.is_floating_point:
        raise ValueError(f"dtype: must be a floating dtype, got {dtype}")
    v = v.to(dtype)
    if not bool(torch.isfinite(v).all()):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return v


def _check_demo(t, y, c: DMPConstants, dtype: torch.dtype) -> tuple[Tensor, Tensor]:
    """Validated (t, y) with broadcast leading dims; every error names its argument."""
    t = _as_real(t, "t", dtype)
    y = _as_real(y, "y", dtype)
    if y.dim() < 2:
        raise ValueError(f"y: expected shape (..., T, D), got {tuple(y.shape)}")
    if t.dim() < 1:
        raise ValueError(f"t: expected shape (..., T), got {tuple(t.shape)}")
    n_t = y.shape[-2]
    if t.shape[-1] != n_t:
        raise ValueError(
            f"t: has {t.shape[-1]} time stamps but y has T = {n_t} samples "
            f"(t {tuple(t.shape)}, y {tuple(y.shape)})"
        )
    try:
        batch = torch.broadcast_shapes(t.shape[:-1], y.shape[:-2])
    except RuntimeError as err:
        raise ValueError(
            f"t: batch shape {tuple(t.shape[:-1])} does not broadcast with y's "
            f"{tuple(y.shape[:-2])}"
        ) from err
    need = max(3, c.n_basis + 1)
    if n_t < need:
        raise ValueError(f"y: T = {n_t} samples is too short, need at least {need}")
    if y.shape[-1] < 1:
        raise ValueError(f"y: has no components (shape {tuple(y.shape)})")
    if not bool((t[..., 1:] > t[..., :-1]).all()):
        raise ValueError("t: time stamps must be strictly increasing along the last dim")
    t = t.expand(*batch, n_t)
    y = y.expand(*batch, *y.shape[-2:])
    return t, y

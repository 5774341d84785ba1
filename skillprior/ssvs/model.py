"""The paper's SSVS model (Sec. IV-B, with the slips of DESIGN.md corrected) as a Pyro model.

For each independent problem (a skill component: one of x, y, z of one skill, one repetition,
one prior), with M features, N demonstrations and K+1 shape parameters:

    γ_j    ~ Bern(p_j)                                   p_j from the (meta-level) prior
    w_jk   ~ N(0, š²) if γ_j = 1 else N(0, ŝ²)           š² = slab_ratio · ŝ²
    σ_k²   ~ Inv-Gamma(a, b)
    w̃_ik   ~ N(Σ_j w_jk φ_ji, σ_k²)

Plates: ``problems`` (dim −3), ``features`` / ``demos`` (dim −2), ``shape_params`` (dim −1), so
that the sites have the shapes gamma (B, M, 1), w (B, M, K1), sigma2 (B, 1, K1) and
w_target (B, N, K1).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import pyro
import pyro.distributions as dist
import torch


@dataclass(frozen=True)
class Hyperparameters:
    """SSVS hyperparameters; defaults are the paper's (ŝ = 0.15, š² = 50 ŝ², a = b = 5)."""

    s_hat: float = 0.15
    slab_ratio: float = 50.0
    a: float = 5.0
    b: float = 5.0

    def __post_init__(self):
        for name in ("s_hat", "slab_ratio", "a", "b"):
            value = getattr(self, name)
            if (not isinstance(value, numbers.Real) or isinstance(value, bool)
                    or not math.isfinite(value) or value <= 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        if self.slab_ratio <= 1.0:
            raise ValueError(
                f"slab_ratio must be > 1 (the slab must be broader than the spike), "
                f"got {self.slab_ratio!r}"
            )

    @property
    def spike_var(self) -> float:
        """ŝ², the prior variance of an irrelevant feature's weights."""
        return float(self.s_hat) ** 2

    @property
    def slab_var(self) -> float:
        """š², the prior variance of a relevant feature's weights."""
        return float(self.slab_ratio) * self.spike_var


def ssvs_model(phi, w_target, prior, s_hat=0.15, slab_ratio=50.0, a=5.0, b=5.0):
    """Pyro model of SSVS with a per-feature relevance prior, for B independent problems.

    Args:
        phi: (B, M, N) object features Φ (features × demos), normalised across demos.
        w_target: (B, N, K1) target shape parameters W̃, normalised across demos.
        prior: (B, M) prior relevance probabilities p(γ_j = 1).
    """
    hyper = Hyperparameters(s_hat, slab_ratio, a, b)
    n_problems, n_features, n_demos, n_shape = _shapes(phi, w_target, prior)
    spike, slab = hyper.spike_var, hyper.slab_var
    shape_plate = pyro.plate("shape_params", n_shape, dim=-1)
    with pyro.plate("problems", n_problems, dim=-3):
        with pyro.plate("features", n_features, dim=-2):
            gamma = pyro.sample("gamma", dist.Bernoulli(probs=prior.unsqueeze(-1)))
            scale = (spike + (slab - spike) * gamma).sqrt()
            with shape_plate:
                w = pyro.sample("w", dist.Normal(torch.zeros_like(scale), scale))
        with shape_plate:
            sigma2 = pyro.sample(
                "sigma2",
                dist.InverseGamma(
                    torch.as_tensor(a, dtype=phi.dtype), torch.as_tensor(b, dtype=phi.dtype)
                ),
            )
            with pyro.plate("demos", n_demos, dim=-2):
                mean = torch.einsum("...mn,...mk->...nk", phi, w)
                pyro.sample("w_target", dist.Normal(mean, sigma2.sqrt()), obs=w_target)


def _shapes(phi, w_target, prior) -> tuple[int, int, int, int]:
    """(B, M, N, K1) of the model's arguments; a ValueError naming the one that does not fit:
    phi (B, M, N), w_target broadcasting to (B, N, K1), prior to (B, M)."""
    for name, x in (("phi", phi), ("w_target", w_target), ("prior", prior)):
        if not isinstance(x, torch.Tensor):
            raise ValueError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    if phi.dim() != 3:
        raise ValueError(f"phi must be (B, M, N) (problems, features, demos), got shape "
                         f"{tuple(phi.shape)}")
    n_problems, n_features, n_demos = phi.shape
    if w_target.dim() < 1 or not _broadcasts(w_target.shape,
                                             (n_problems, n_demos, w_target.shape[-1])):
        raise ValueError(f"w_target must be (B, N, K1) = ({n_problems}, {n_demos}, K1) for phi "
                         f"of shape {tuple(phi.shape)}, got shape {tuple(w_target.shape)}")
    if not _broadcasts(prior.shape, (n_problems, n_features)):
        raise ValueError(f"prior must be (B, M) = ({n_problems}, {n_features}) for phi of shape "
                         f"{tuple(phi.shape)}, got shape {tuple(prior.shape)}")
    return n_problems, n_features, n_demos, int(w_target.shape[-1])


def _broadcasts(shape, target: tuple[int, ...]) -> bool:
    """Whether ``shape`` broadcasts to exactly ``target``."""
    try:
        return tuple(torch.broadcast_shapes(tuple(shape), target)) == target
    except RuntimeError:
        return False

"""The collapsed Gibbs sweep: γ updated with the weights w integrated out.

Given γ and σ², w̃_k ~ N(0, σ_k² I + Φᵀ D_γ Φ) (N×N), so γ_j | γ_−j, σ², w̃ needs only N×N algebra:
flipping γ_j changes the covariance by a rank-one term (matrix determinant lemma, Sherman-Morrison)
evaluated through the Cholesky factors of the K+1 covariances. With N ≈ 5 demos against M ≈ 27
features this beats the paper's M-dimensional weight draws, and it mixes far better: an
irrelevant feature's γ_j is no longer pinned by its own near-zero weights.

After the γ_j updates, σ² is refreshed exactly: either through the noise ε_k = w̃_k − Φᵀ w_k with w
integrated out (``sample_weights=False``, the default: N numbers per k) or through w itself
(``sample_weights=True``, which also returns the weights as the ``w`` site).

Two compiled sweeps (``sweep``), the same conditionals, different round-off:

* ``"lanes"`` (the default; :mod:`skillprior.ssvs.sweeps_simd`): problems in blocks of up to 32 in
  structure-of-arrays layout, vectorised across the problems, the inverse covariances updated by
  Sherman-Morrison after each flip. σ² through the noise only (no ``sample_weights``).
* ``"per_problem"`` (:mod:`skillprior.ssvs.sweeps`, the kernel before the lane sweep): one
  problem at a time, Cholesky factors recomputed after each flip; the only sweep with
  ``sample_weights=True``, and the default there.

Both are exact; their chains agree until a round-off difference first changes a γ decision,
then part. The contract: for one kernel (one ``sweep``), ``MCMC(kernel)`` (one compiled sweep
per ``sample``), ``run_sweeps`` and ``select_features`` (every sweep in one compiled call) give
the same draws for the same seed, bit for bit, whatever the number of threads.
"""

from __future__ import annotations

import numpy as np
import torch

from skillprior.ssvs import sweeps, sweeps_simd
from skillprior.ssvs.gibbs import SSVSGibbsKernel
from skillprior.ssvs.model import ssvs_model

SWEEPS = ("lanes", "per_problem")


class CollapsedGibbs(SSVSGibbsKernel):
    """Collapsed Gibbs kernel; usable as ``MCMC(CollapsedGibbs(ssvs_model), ...)``.

    ``gamma_prob`` is p(γ_j = 1 | γ_−j, σ², w̃), so its sample mean is a Rao-Blackwellised
    estimate of the inclusion probability. ``sweep``: ``"lanes"`` or ``"per_problem"`` (module
    docstring); None picks ``"lanes"``, or ``"per_problem"`` with ``sample_weights=True``.
    """

    def __init__(self, model=ssvs_model, *, generator: torch.Generator | None = None,
                 init_sigma2: float = 1.0, sample_weights: bool = False,
                 sweep: str | None = None):
        super().__init__(model, generator=generator, init_sigma2=init_sigma2)
        self.samples_weights = bool(sample_weights)
        if sweep is None:
            sweep = "per_problem" if self.samples_weights else "lanes"
        if sweep not in SWEEPS:
            raise ValueError(f"sweep must be one of {list(SWEEPS)}, got {sweep!r}")
        if sweep == "lanes" and self.samples_weights:
            raise ValueError("sweep='lanes' integrates the weights out; sample_weights=True "
                             "needs sweep='per_problem'")
        self.sweep = sweep

    def _run(self, state, keys, n_warmup, gamma_sum, prob_sum):
        n_problems, n_features, _, n_shape = self.shape
        gamma = state["gamma"][..., 0].contiguous()
        sigma2 = state["sigma2"][:, 0, :].contiguous()
        prob = torch.empty_like(gamma)
        if self.samples_weights:
            w = state["w"]
        else:
            w = torch.empty(n_problems, n_features, n_shape, dtype=torch.float64)  # unused
        flips = np.zeros(n_problems, dtype=np.int64)
        h = self.hyper
        if self.sweep == "lanes":
            sweeps_simd.lanes_run(
                self._phi, self._y, self._logit_prior, gamma.numpy(), sigma2.numpy(),
                h.spike_var, h.slab_var, self._a_post, float(h.b), keys, n_warmup,
                prob.numpy(), gamma_sum, prob_sum, flips,
            )
            state["gamma"] = gamma.unsqueeze(-1)
            state["sigma2"] = sigma2.unsqueeze(1)
            state["gamma_prob"] = prob.unsqueeze(-1)
            return flips
        sweeps.collapsed_run(
            self._phi, self._y, self._logit_prior, gamma.numpy(), sigma2.numpy(),
            h.spike_var, h.slab_var, self._a_post, float(h.b), keys, n_warmup,
            self.samples_weights, w.numpy(), prob.numpy(), gamma_sum, prob_sum, flips,
        )
        state["gamma"] = gamma.unsqueeze(-1)
        state["sigma2"] = sigma2.unsqueeze(1)
        state["gamma_prob"] = prob.unsqueeze(-1)
        if self.samples_weights:
            state["w"] = w
        return flips

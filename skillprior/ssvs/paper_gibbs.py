"""The paper's Gibbs sweep (Sec. IV-C): w | γ, σ²; then σ² | w; then γ | w, one feature at a time.

The conditionals, corrected as in DESIGN.md: w_k ~ N((ΦΦᵀ + σ_k² R⁻¹)⁻¹ Φ w̃_k, (R⁻¹ + σ_k⁻² ΦΦᵀ)⁻¹)
(drawn in N×N algebra by Matheron's rule), σ_k² ~ Inv-Gamma(a + N/2, b + ½‖w̃_k − Φᵀ w_k‖²), and
γ_j ~ Bern of the slab-versus-spike density ratio of the whole vector w_j (over k).
"""

from __future__ import annotations

import numpy as np
import torch

from skillprior.ssvs import sweeps
from skillprior.ssvs.gibbs import SSVSGibbsKernel


class PaperGibbs(SSVSGibbsKernel):
    """The paper's three-block Gibbs kernel; usable as ``MCMC(PaperGibbs(ssvs_model), ...)``.

    ``gamma_prob`` is p(γ_j = 1 | w_j), so its sample mean is a Rao-Blackwellised estimate.
    """

    samples_weights = True

    def _run(self, state, keys, n_warmup, gamma_sum, prob_sum):
        gamma = state["gamma"][..., 0].contiguous()
        sigma2 = state["sigma2"][:, 0, :].contiguous()
        w = state["w"]
        prob = torch.empty_like(gamma)
        flips = np.zeros(gamma.shape[0], dtype=np.int64)
        h = self.hyper
        sweeps.paper_run(
            self._phi, self._y, self._logit_prior, gamma.numpy(), sigma2.numpy(), w.numpy(),
            h.spike_var, h.slab_var, self._a_post, float(h.b), keys, n_warmup, prob.numpy(),
            gamma_sum, prob_sum, flips,
        )
        state["gamma"] = gamma.unsqueeze(-1)
        state["sigma2"] = sigma2.unsqueeze(1)
        state["gamma_prob"] = prob.unsqueeze(-1)
        return flips

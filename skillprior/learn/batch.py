"""Problems gathered for ONE :func:`skillprior.ssvs.select_features` call.

:class:`SSVSBatch` gathers any number of problems with different numbers of features M: each is
padded to the largest M with features that are constant (zero) across the demos, which the
sampler flags as constant and never selects; their rows of Φ are zero, so they change neither
the likelihood nor any other feature's conditional. Their prior is :data:`PAD_PRIOR`, the
smallest the priors give (:data:`skillprior.prior.meta.PROB_EPS`): a padded feature then leaves
γ = 1 in the first sweep and stays at 0 (each sweep still draws its uniform, so every other
draw is the same), where with ½ it flipped every other sweep and each flip cost the sampler a
refactorisation that changes nothing (the results do not depend on it, tested bit for bit).
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from skillprior.names import COMPONENTS
from skillprior.prior import PROB_EPS
from skillprior.ssvs import select_features

PAD_PRIOR = PROB_EPS
"""The prior of the features a problem is padded with (module docstring)."""
SSVS_PASSED = ("phi", "w_target", "prior", "seed", "progress")
"""select_features arguments the experiments set themselves (never from the ssvs config)."""
SSVS_INTS = ("num_samples", "warmup", "num_chains")


def ssvs_keys() -> tuple[str, ...]:
    """The settings :func:`select_features` accepts (its keyword arguments but
    :data:`SSVS_PASSED`), read from its signature, so a new option (e.g. a ``scaling`` of Φ and
    W̃) in ``conf/ssvs/*.yaml`` reaches it without a list to keep in step here."""
    params = inspect.signature(select_features).parameters
    return tuple(k for k, p in params.items() if k not in SSVS_PASSED
                 and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD))


def ssvs_kwargs(cfg: Mapping | None) -> dict:
    """The :func:`select_features` settings of a ``conf/ssvs/*.yaml`` mapping: every key its
    signature accepts (:func:`ssvs_keys`; null values and other keys dropped), the sweep counts
    as ints."""
    cfg = dict(cfg or {})
    out = {k: cfg[k] for k in ssvs_keys() if k in cfg and cfg[k] is not None}
    for k in SSVS_INTS:
        if k in out:
            out[k] = int(out[k])
    return out


@dataclass
class SSVSBatch:
    """Problems gathered for one :func:`select_features` call, padded to a common M."""

    phis: list = field(default_factory=list)
    ws: list = field(default_factory=list)
    priors: list = field(default_factory=list)
    result: object = None
    seconds: float = 0.0  # wall time of the select_features call(s)
    pad_prior: float = PAD_PRIOR  # the padded features' prior (no effect on any result)

    def add(self, phi: np.ndarray, w_target: np.ndarray, prior: np.ndarray) -> int:
        """One problem: phi (M, N), w_target (N, K+1), prior (M,); returns its index."""
        phi, w, pr = np.asarray(phi, float), np.asarray(w_target, float), np.asarray(prior, float)
        if phi.ndim != 2 or w.shape[0] != phi.shape[1] or pr.shape != (phi.shape[0],):
            raise ValueError(f"problem shapes phi {phi.shape}, w_target {w.shape}, "
                             f"prior {pr.shape} do not fit (M, N), (N, K+1), (M,)")
        if self.ws and (w.shape != self.ws[0].shape):
            raise ValueError(f"all problems need the same (N, K+1); got {w.shape}, "
                             f"first {self.ws[0].shape}")
        self.phis.append(phi)
        self.ws.append(w)
        self.priors.append(pr)
        return len(self.phis) - 1

    def __len__(self) -> int:
        return len(self.phis)

    def run(self, seed: int = 0, progress: bool = False, **ssvs) -> SSVSBatch:
        """Select the features of every problem in one call."""
        if not self.phis:
            return self
        m = max(p.shape[0] for p in self.phis)
        n = self.phis[0].shape[1]
        phi = np.zeros((len(self), m, n))
        prior = np.full((len(self), m), self.pad_prior)
        for i, (p, pr) in enumerate(zip(self.phis, self.priors, strict=True)):
            phi[i, : p.shape[0]] = p
            prior[i, : p.shape[0]] = pr
        tic = time.perf_counter()
        self.result = select_features(phi, np.stack(self.ws), prior, seed=int(seed),
                                      progress=progress, **ssvs)
        self.seconds += time.perf_counter() - tic
        return self

    def selected(self, i: int) -> np.ndarray:
        """(M,) bool: the features selected for problem ``i``."""
        return self.result.selected[i, : self.phis[i].shape[0]].numpy()

    def inclusion_prob(self, i: int) -> np.ndarray:
        return self.result.inclusion_prob[i, : self.phis[i].shape[0]].numpy()

    def coefficients(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Raw-scale weights (M, K+1) and intercept (K+1,) of problem ``i``'s regression."""
        m = self.phis[i].shape[0]
        return (self.result.weights[i, :m].numpy(), self.result.intercept[i].numpy())


def add_skill_problems(batch: SSVSBatch, sd, demos, probs: Mapping) -> dict[str, list[int]]:
    """Queue one SSVS problem per prior and component of skill ``sd`` on the demos ``demos``;
    returns prior → the components' tickets in ``batch``."""
    phi = sd.phi[:, demos]
    return {name: [batch.add(phi, sd.w_target[c][demos], probs[name][c])
                   for c in range(len(COMPONENTS))] for name in probs}

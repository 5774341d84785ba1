"""Feature selection: normalise, sample γ with a Gibbs kernel (compiled sweeps), vote,
then fit the selected features' weights by linear regression."""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from functools import partial

import torch

from skillprior.ssvs.collapsed_gibbs import CollapsedGibbs
from skillprior.ssvs.gibbs import ssvs_problem
from skillprior.ssvs.model import Hyperparameters, ssvs_model
from skillprior.ssvs.paper_gibbs import PaperGibbs
from skillprior.ssvs.preprocess import (
    DEFAULT_SCALING,
    Standardised,
    as_float64,
    check_scaling,
    standardise,
)

KERNELS = {"collapsed": CollapsedGibbs,
           "collapsed_per_problem": partial(CollapsedGibbs, sweep="per_problem"),
           "paper": PaperGibbs}
"""Kernel names: ``collapsed`` (the lane sweep), ``collapsed_per_problem`` (the same kernel's
per-problem Cholesky sweep: other round-off, so other draws), ``paper``."""


@dataclass(frozen=True)
class FeatureSelection:
    """Result of :func:`select_features`; leading dims ``...`` are the problems' batch dims.

    inclusion_prob (..., M): Rao-Blackwellised posterior p(γ_j = 1 | data).
    inclusion_freq (..., M): fraction of γ samples equal to 1 (what the vote uses).
    selected (..., M) bool: majority vote (freq > 0.5), never a constant feature.
    constant (..., M) bool: features that do not vary across the demos.
    weights (..., M, K1), intercept (..., K1): raw-scale regression on the selected features,
        w̃ ≈ intercept + Σ_j weights_j φ_j (zero weights for unselected features).
    r_hat (..., M): Gelman-Rubin statistic of the γ_j indicators across chains (1 is ideal).
    """

    inclusion_prob: torch.Tensor
    inclusion_freq: torch.Tensor
    selected: torch.Tensor
    constant: torch.Tensor
    weights: torch.Tensor
    intercept: torch.Tensor
    r_hat: torch.Tensor
    kernel: str
    num_samples: int
    warmup: int
    num_chains: int
    seed: int

    def predict(self, phi) -> torch.Tensor:
        """Target shape parameters (..., K1) for raw features phi (..., M)."""
        phi = as_float64(phi, "phi")  # NaN or inf is refused: 0 · NaN would poison every output
        n_features = self.weights.shape[-2]
        if phi.dim() < 1 or phi.shape[-1] != n_features:
            raise ValueError(f"phi must be (..., M) with M = {n_features} features, got shape "
                             f"{tuple(phi.shape)}")
        try:
            torch.broadcast_shapes(phi.shape[:-1], self.weights.shape[:-2])
        except RuntimeError as err:
            raise ValueError(f"phi's batch dims {tuple(phi.shape[:-1])} do not broadcast with "
                             f"the problems' {tuple(self.weights.shape[:-2])}") from err
        return self.intercept + torch.einsum("...m,...mk->...k", phi, self.weights)


def select_features(phi, w_target, prior, *, num_samples: int = 1000, warmup: int = 200,
                    num_chains: int = 4, kernel: str = "collapsed", seed: int = 0,
                    s_hat: float = 0.15, slab_ratio: float = 50.0, a: float = 5.0,
                    b: float = 5.0, min_feature_std: float = 0.0,
                    scaling: str = DEFAULT_SCALING, progress: bool = False) -> FeatureSelection:
    """Select the relevant features of a batch of independent problems by SSVS.

    Args:
        phi: (..., M, N) object features Φ (features × demos), tensor or numpy array.
        w_target: (..., N, K+1) target shape parameters W̃ of the N demos.
        prior: (..., M) prior relevance probabilities, strictly inside (0, 1).
        num_samples: sweeps kept per chain.
        warmup: sweeps discarded first.
        num_chains: independent chains, all started at γ = 1 (the paper's initialisation).
        kernel: ``"collapsed"`` (default, w integrated out), ``"collapsed_per_problem"`` (the
            same kernel through its per-problem sweep, as before the lane sweep) or ``"paper"``.
        seed: seeds the sampler's own ``torch.Generator``; the global RNG is untouched.
        min_feature_std: features varying less than this across the demos count as constant
            (posterior = prior, never selected); see ``preprocess.standardise``.
        scaling: how Φ and W̃ are scaled across the demos before sampling (see
            :mod:`skillprior.ssvs.preprocess`): ``"physical"`` (default: one common unit per
            problem, the std of w̃_0, so the weights keep their physical meaning),
            ``"column"`` (each row of Φ and column of W̃ to unit variance), ``"component"``
            (rows of Φ to unit variance, one scale for all of W̃) or ``"raw"`` (centred only).
            The final regression on the selected features does not depend on it.
        progress: show a progress bar over the sweeps (tqdm, stderr): the compiled sweeps in
            :data:`~skillprior.ssvs.gibbs.PROGRESS_CALLS` calls instead of one, the same draws
            (it was Pyro's per-sweep loop, 2.5× slower in the experiment app).
    """
    for name, value, low in (("num_samples", num_samples, 1), ("warmup", warmup, 0),
                             ("num_chains", num_chains, 1)):
        if not isinstance(value, numbers.Integral) or isinstance(value, bool) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    num_samples, warmup, num_chains = int(num_samples), int(warmup), int(num_chains)
    if not isinstance(seed, numbers.Integral) or isinstance(seed, bool):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    if kernel not in KERNELS:
        raise ValueError(f"kernel must be one of {sorted(KERNELS)}, got {kernel!r}")
    check_scaling(scaling)
    hyper = Hyperparameters(s_hat, slab_ratio, a, b)
    problem = standardise(phi, w_target, prior, min_feature_std, scaling=scaling)
    n_problems, n_features, _ = problem.phi.shape
    if n_problems == 0:  # a batch dim of size 0: nothing to sample
        return _empty(problem, kernel=kernel, num_samples=num_samples, warmup=warmup,
                      num_chains=num_chains, seed=int(seed))

    # Chains are folded into the problem batch: one vectorised sweep advances all of them.
    def rep(t):
        return t.repeat(num_chains, *([1] * (t.dim() - 1)))

    generator = torch.Generator().manual_seed(int(seed))
    gibbs = KERNELS[kernel](ssvs_model, generator=generator)
    args = (rep(problem.phi), rep(problem.w_target), rep(problem.prior), hyper.s_hat,
            hyper.slab_ratio, hyper.a, hyper.b)
    # every sweep of every chain in compiled calls (one, or PROGRESS_CALLS for the bar: the
    # same draws), the model not traced
    problem_args = (ssvs_problem(*args[:3], hyper), warmup, num_samples)
    if progress:
        from tqdm import tqdm

        with tqdm(total=warmup + num_samples, desc="SSVS sweeps", unit="sweep") as bar:
            sums = gibbs.run_problem_sweeps(*problem_args, progress=bar.update)
    else:
        sums = gibbs.run_problem_sweeps(*problem_args)
    gamma_sum, prob_sum = sums.gamma_sum, sums.prob_sum

    chain_freq = (gamma_sum / num_samples).reshape(num_chains, n_problems, n_features)
    freq = chain_freq.mean(0)
    inclusion = (prob_sum / num_samples).reshape(num_chains, n_problems, n_features).mean(0)
    constant = problem.constant
    # A constant feature's posterior is its prior, exactly (its normalised row is zero).
    inclusion = torch.where(constant, problem.prior, inclusion)
    selected = (freq > 0.5) & ~constant
    # The regression is on the column-standardised problem whatever the sampler's scaling, so
    # its minimum-norm solution is the one skillprior.learn.regression.regress computes.
    weights, intercept = _regress(
        problem if scaling == "column"
        else standardise(phi, w_target, prior, min_feature_std, scaling="column"), selected)
    shape = problem.batch_shape
    return FeatureSelection(
        inclusion_prob=inclusion.reshape(*shape, n_features),
        inclusion_freq=freq.reshape(*shape, n_features),
        selected=selected.reshape(*shape, n_features),
        constant=constant.reshape(*shape, n_features),
        weights=weights.reshape(*shape, n_features, weights.shape[-1]),
        intercept=intercept.reshape(*shape, intercept.shape[-1]),
        r_hat=_binary_r_hat(chain_freq, num_samples).reshape(*shape, n_features),
        kernel=kernel, num_samples=num_samples, warmup=warmup, num_chains=num_chains,
        seed=int(seed),
    )


def _empty(problem: Standardised, **settings) -> FeatureSelection:
    """The result for a batch without problems: every array of the batch's shape (a dim of
    size 0) with its M features and K1 shape parameters."""
    n_features, n_shape = problem.phi.shape[1], problem.w_target.shape[-1]

    def zeros(*shape, dtype=torch.float64):
        return torch.zeros(*problem.batch_shape, *shape, dtype=dtype)

    return FeatureSelection(
        inclusion_prob=zeros(n_features), inclusion_freq=zeros(n_features),
        selected=zeros(n_features, dtype=torch.bool), constant=zeros(n_features, dtype=torch.bool),
        weights=zeros(n_features, n_shape), intercept=zeros(n_shape), r_hat=zeros(n_features),
        **settings)


def _regress(problem: Standardised, selected: torch.Tensor):
    """Least squares (minimum norm) of the normalised targets on the selected features.

    Returns raw-scale weights (B, M, K1) and intercepts (B, K1).
    """
    design = (problem.phi * selected[..., None]).transpose(-1, -2)  # (B, N, M)
    beta = torch.linalg.pinv(design) @ problem.w_target  # (B, M, K1)
    weights = beta * problem.w_std[:, None, :] / problem.phi_std[:, :, None]
    weights = weights * selected[..., None]
    intercept = problem.w_mean - torch.einsum("bm,bmk->bk", problem.phi_mean, weights)
    return weights, intercept


def _binary_r_hat(chain_freq: torch.Tensor, n: int) -> torch.Tensor:
    """Gelman-Rubin R̂ of 0/1 indicators from their per-chain means (C, ...)."""
    if chain_freq.shape[0] < 2 or n < 2:
        return torch.full(chain_freq.shape[1:], float("nan"), dtype=torch.float64)
    within = (chain_freq * (1 - chain_freq) * n / (n - 1)).mean(0)
    between = chain_freq.var(0, correction=1)  # = B / n in Gelman's notation
    pooled = (n - 1) / n * within + between
    r_hat = torch.sqrt(pooled / within)
    return torch.where(within > 0, r_hat,
                       torch.where(between > 0, torch.full_like(r_hat, float("inf")),
                                   torch.ones_like(r_hat)))

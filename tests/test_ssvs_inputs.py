"""SSVS on inputs at the edge: an empty batch (B = 0) and model arguments of the wrong shape."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
from pyro.infer import MCMC

from skillprior.ssvs import select_features
from skillprior.ssvs.collapsed_gibbs import CollapsedGibbs
from skillprior.ssvs.gibbs import ssvs_problem
from skillprior.ssvs.model import Hyperparameters, ssvs_model
from skillprior.ssvs.paper_gibbs import PaperGibbs

SHORT = {"num_samples": 5, "warmup": 1, "num_chains": 2}


@pytest.mark.parametrize("batch", [(0,), (2, 0), (0, 3)])
def test_empty_batch_gives_an_empty_result_of_the_right_shapes(batch):
    m, n, k1 = 5, 6, 3
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no torch warning about an empty std either
        res = select_features(np.zeros((*batch, m, n)), np.zeros((*batch, n, k1)),
                              np.full((*batch, m), 0.3), **SHORT)
    for name, shape, dtype in (("inclusion_prob", (m,), torch.float64),
                               ("inclusion_freq", (m,), torch.float64),
                               ("selected", (m,), torch.bool), ("constant", (m,), torch.bool),
                               ("weights", (m, k1), torch.float64),
                               ("intercept", (k1,), torch.float64),
                               ("r_hat", (m,), torch.float64)):
        value = getattr(res, name)
        assert tuple(value.shape) == (*batch, *shape) and value.dtype == dtype, name
    assert (res.num_samples, res.warmup, res.num_chains) == (5, 1, 2)
    assert tuple(res.predict(np.zeros((*batch, m))).shape) == (*batch, k1)


def test_empty_batch_still_checks_its_inputs():
    with pytest.raises(ValueError, match="N >= 2"):
        select_features(np.zeros((0, 5, 1)), np.zeros((0, 1, 3)), np.full((0, 5), 0.3), **SHORT)
    with pytest.raises(ValueError, match="prior must have shape"):
        select_features(np.zeros((0, 5, 6)), np.zeros((0, 6, 3)), np.full((0, 4), 0.3), **SHORT)


def test_an_empty_problem_read_without_the_model_is_refused():
    with pytest.raises(ValueError, match="empty problem: B, M, N, K1 = 0, 5, 6, 3"):
        ssvs_problem(torch.zeros(0, 5, 6), torch.zeros(0, 6, 3), torch.full((0, 5), 0.3),
                     Hyperparameters())


def _problem(b=2, m=5, n=6, k1=3):
    g = torch.Generator().manual_seed(0)
    phi = torch.randn(b, m, n, generator=g, dtype=torch.float64)
    w = torch.randn(b, n, k1, generator=g, dtype=torch.float64)
    return phi, w, torch.full((b, m), 0.3, dtype=torch.float64)


def _mcmc(kernel, *args):
    MCMC(kernel(ssvs_model), num_samples=3, warmup_steps=1, disable_progbar=True).run(*args)


@pytest.mark.parametrize("kernel", [CollapsedGibbs, PaperGibbs])
def test_model_shape_errors_name_the_argument(kernel):
    phi, w, prior = _problem()
    cases = [
        ((phi[0], w, prior), r"phi must be \(B, M, N\).*got shape \(5, 6\)"),
        ((phi.reshape(-1), w, prior), r"phi must be \(B, M, N\)"),
        ((phi, w[:, :4], prior), r"w_target must be \(B, N, K1\) = \(2, 6, K1\).*\(2, 4, 3\)"),
        ((phi, w, prior[:, :3]), r"prior must be \(B, M\) = \(2, 5\).*\(2, 3\)"),
        ((phi, w, prior[:1, :3]), r"prior must be \(B, M\)"),
        ((phi.numpy(), w, prior), r"phi must be a torch\.Tensor, got ndarray"),
        ((phi, w, 0.3), r"prior must be a torch\.Tensor, got float"),
    ]
    for args, match in cases:
        with pytest.raises(ValueError, match=match):
            _mcmc(kernel, *args)


def test_model_accepts_what_broadcasts():
    """A prior of shape (M,) or (1, M) broadcasts over the problems, as before."""
    phi, w, prior = _problem()
    for p in (prior[0], prior[:1]):
        _mcmc(CollapsedGibbs, phi, w, p)

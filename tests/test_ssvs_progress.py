"""select_features(progress=True) shows a bar over the compiled sweeps, split into
PROGRESS_CALLS calls that draw exactly what one call draws (it used to run Pyro's per-sweep loop:
2.5x the wall time of progress=False in the experiment app, 54.6 s against 21.7 s)."""

from __future__ import annotations

import pyro.infer
import pytest
import torch

from skillprior.ssvs import select_features
from skillprior.ssvs.gibbs import PROGRESS_CALLS, ssvs_problem
from skillprior.ssvs.model import Hyperparameters
from skillprior.ssvs.preprocess import standardise
from skillprior.ssvs.select import KERNELS


def _problem(seed: int, batch: int = 3, m: int = 6, n: int = 5, k1: int = 5):
    g = torch.Generator().manual_seed(seed)
    phi = torch.randn(batch, m, n, generator=g, dtype=torch.float64)
    w = torch.randn(batch, n, k1, generator=g, dtype=torch.float64)
    w[..., 0] += 2.0 * phi[:, 0, :]  # feature 0 moves the goal
    prior = torch.full((batch, m), 0.2, dtype=torch.float64)
    return phi, w, prior


@pytest.mark.parametrize("kernel", sorted(KERNELS))
@pytest.mark.parametrize("warmup, samples", [(7, 90), (0, 30), (3, 2)])
def test_split_calls_draw_what_one_call_draws(kernel, warmup, samples):
    p = standardise(*_problem(1))
    problem = ssvs_problem(p.phi, p.w_target, p.prior, Hyperparameters())
    one = KERNELS[kernel](generator=torch.Generator().manual_seed(5)).run_problem_sweeps(
        problem, warmup, samples)
    steps = []
    split = KERNELS[kernel](generator=torch.Generator().manual_seed(5)).run_problem_sweeps(
        problem, warmup, samples, progress=steps.append)
    assert sum(steps) == warmup + samples and len(steps) == min(PROGRESS_CALLS, warmup + samples)
    assert torch.equal(one.gamma_sum, split.gamma_sum)
    assert torch.equal(one.prob_sum, split.prob_sum)
    for site in ("gamma", "sigma2"):
        assert torch.equal(one.state[site], split.state[site]), site
    assert one.gamma_sum.sum() > 0  # something was summed (the comparison can fail)


def test_the_progress_bar_runs_compiled_sweeps_not_pyros_loop(monkeypatch, capsys):
    def refuse(*args, **kwargs):
        raise AssertionError("select_features(progress=True) ran pyro.infer.MCMC's loop")

    monkeypatch.setattr(pyro.infer, "MCMC", refuse)
    phi, w, prior = _problem(2)
    shown = select_features(phi, w, prior, num_samples=80, warmup=10, num_chains=2, seed=3,
                            progress=True)
    quiet = select_features(phi, w, prior, num_samples=80, warmup=10, num_chains=2, seed=3)
    for field in ("inclusion_prob", "inclusion_freq", "selected", "weights", "r_hat"):
        assert torch.equal(getattr(quiet, field), getattr(shown, field)), field
    bar = capsys.readouterr().err
    assert "SSVS sweeps" in bar and "90/90" in bar

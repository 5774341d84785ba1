"""Benchmark SSVS feature selection: wall time and accuracy of both Gibbs kernels.

    .venv/bin/python scripts/bench_ssvs.py [--out outputs/bench/ssvs.json] [--repeats 5]

1. Wall time of ``select_features`` (M = 27, N = 5, K+1 = 5, 200 + 1000 sweeps) per kernel
   (``collapsed``: the lane sweep; ``collapsed_per_problem``: the same kernel's per-problem
   sweep, measured in the same run for the ratio; ``paper``), for
   one problem with 1 chain, for 540 such problems in one batch (9 skills × 3 components × 10
   repetitions × 2 priors) with 1 and with 4 chains, and for one problem through Pyro's per-sweep
   loop (``MCMC(kernel)``, the kernel API: the same draws); medians over repeats, after a warm-up
   call (numba compiles once per machine and caches the result; the first call is reported
   separately). The load average at the start is recorded: on a shared machine the ratios of one
   run are the reliable part.
2. Accuracy at the paper's budget (200 + 1000 sweeps, 4 chains): max |p̂_j − p_j| against exact
   enumeration, averaged over 20 random problems with M = 8, per kernel; and the paper's kernel
   again with as many sweeps as fit in the collapsed kernel's wall time.

The last line on stdout is the JSON summary (``batch540_1chain_s``, ``batch540_4chain_s``,
``one_problem_1chain_s`` for the collapsed kernel, ``collapsed_per_problem_*`` and ``paper_*``
for the others, ``ratio_*_lanes_over_per_problem``, the load average at start and end); the whole
result goes to ``--out`` (written atomically).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from importlib.metadata import version
from pathlib import Path

import numba
import numpy as np
import pyro.infer
import torch

from skillprior.runs.machine import load_average, machine_stamp
from skillprior.ssvs import KERNELS, exact_inclusion_probs, select_features, ssvs_model
from skillprior.ssvs.preprocess import standardise

SWEEPS = {"warmup": 200, "num_samples": 1000}


def random_problems(n_problems, m, n=5, k1=5, n_relevant=3, seed=0):
    """Φ (B, M, N), W̃ (B, N, K1), prior (B, M): a few relevant features, noisy targets."""
    rng = np.random.default_rng(seed)
    phi = rng.normal(size=(n_problems, m, n))
    w = np.zeros((n_problems, m, k1))
    for b in range(n_problems):
        idx = rng.choice(m, size=n_relevant, replace=False)
        w[b, idx] = rng.normal(size=(n_relevant, k1)) + rng.choice([-1.0, 1.0], (n_relevant, 1))
    y = np.einsum("bmn,bmk->bnk", phi, w) + 0.3 * rng.normal(size=(n_problems, n, k1))
    prior = rng.uniform(0.05, 0.5, size=(n_problems, m))
    return phi, y, prior


def timed(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), times


def mcmc_one_problem(kernel, phi, y, prior):
    """One problem, one chain, through pyro.infer.MCMC's per-sweep loop (the kernel API)."""
    p = standardise(phi, y, prior)
    gibbs = KERNELS[kernel](ssvs_model, generator=torch.Generator().manual_seed(0))
    mcmc = pyro.infer.MCMC(gibbs, num_samples=SWEEPS["num_samples"],
                           warmup_steps=SWEEPS["warmup"], save_params=["gamma_prob"],
                           disable_progbar=True)
    mcmc.run(p.phi, p.w_target, p.prior)


def write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="outputs/bench/ssvs.json")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--accuracy-problems", type=int, default=20)
    parser.add_argument("--kernels", default="collapsed,collapsed_per_problem,paper")
    args = parser.parse_args()
    kernels = args.kernels.split(",")

    result = {
        **machine_stamp(),
        "versions": {"numba_threads": numba.get_num_threads(), "torch": torch.__version__,
                     "numba": version("numba"), "pyro": version("pyro-ppl")},
        "sweeps": SWEEPS, "repeats": args.repeats, "timing": {}, "accuracy": {},
    }
    one = [a[0] for a in random_problems(1, 27)]
    batch = random_problems(540, 27, seed=1)
    summary = {"load_average_start": result["load_average_start"]}
    for kernel in kernels:
        start = time.perf_counter()
        select_features(*one, kernel=kernel, num_chains=1)
        select_features(*batch, kernel=kernel, num_chains=1, warmup=0, num_samples=5)
        mcmc_one_problem(kernel, *one)
        first = time.perf_counter() - start
        few = max(1, args.repeats // 2 + 1)
        rows = {
            "one_problem_1chain_s": timed(
                lambda k=kernel: select_features(*one, kernel=k, num_chains=1), args.repeats),
            "one_problem_4chain_s": timed(
                lambda k=kernel: select_features(*one, kernel=k, num_chains=4), args.repeats),
            "batch540_1chain_s": timed(
                lambda k=kernel: select_features(*batch, kernel=k, num_chains=1), few),
            "batch540_4chain_s": timed(
                lambda k=kernel: select_features(*batch, kernel=k, num_chains=4), few),
            "one_problem_1chain_pyro_mcmc_s": timed(
                lambda k=kernel: mcmc_one_problem(k, *one), few),
        }
        result["timing"][kernel] = {"first_calls_s": first,
                                    **{name: median for name, (median, _) in rows.items()},
                                    "runs_s": {name: runs for name, (_, runs) in rows.items()}}
        prefix = "" if kernel == "collapsed" else f"{kernel}_"
        summary.update({prefix + name: round(median, 4) for name, (median, _) in rows.items()})
        print(f"{kernel:9s}  " + "   ".join(f"{name} {median:.3f}"
                                           for name, (median, _) in rows.items())
              + f"   (first calls {first:.1f} s)", flush=True)

    phi, y, prior = random_problems(args.accuracy_problems, 8, seed=2)
    exact = np.stack([exact_inclusion_probs(phi[i], y[i], prior[i]) for i in range(len(phi))])

    def accuracy(kernel, warmup=200, samples=1000):
        start = time.perf_counter()
        res = select_features(phi, y, prior, kernel=kernel, warmup=warmup, num_samples=samples)
        wall = time.perf_counter() - start
        err = np.abs(res.inclusion_prob.numpy() - exact).max(-1)
        return {"mean_max_abs_error": float(err.mean()), "median_max_abs_error":
                float(np.median(err)), "wall_s": wall, "sweeps": warmup + samples}

    for kernel in kernels:
        accuracy(kernel, 5, 5)  # warm-up
        result["accuracy"][kernel] = accuracy(kernel)
    acc = result["accuracy"]
    if {"collapsed", "paper"} <= set(kernels):  # the paper's kernel with the collapsed's time
        scale = acc["collapsed"]["wall_s"] / acc["paper"]["wall_s"]
        sweeps = max(1200, round(1200 * scale))
        acc["paper_equal_time"] = accuracy("paper", sweeps // 6, sweeps - sweeps // 6)
        acc["error_ratio_paper_equal_time_over_collapsed"] = (
            acc["paper_equal_time"]["mean_max_abs_error"] / acc["collapsed"]["mean_max_abs_error"])
    for name, a in acc.items():
        if isinstance(a, dict):
            print(f"{name:17s} mean max|error| {a['mean_max_abs_error']:.4f} over "
                  f"{args.accuracy_problems} problems, {a['sweeps']} sweeps, {a['wall_s']:.2f} s")
            summary[f"accuracy_{name}_mean_max_abs_error"] = round(a["mean_max_abs_error"], 5)
    if {"collapsed", "collapsed_per_problem"} <= set(kernels):  # new / old, from this one run
        for name in ("one_problem_1chain_s", "batch540_1chain_s", "batch540_4chain_s"):
            summary[f"ratio_{name[:-2]}_lanes_over_per_problem"] = round(
                result["timing"]["collapsed"][name]
                / result["timing"]["collapsed_per_problem"][name], 3)
    summary["load_average_end"] = result["load_average_end"] = load_average()
    result["summary"] = summary

    out = Path(args.out)
    write_atomic(out, json.dumps(result, indent=2))
    print(f"wrote {out}")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()

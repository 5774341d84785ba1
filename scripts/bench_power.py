"""Power benchmark: can the data move SSVS's posteriors, per scaling of Φ and W̃?

    .venv/bin/python scripts/bench_power.py [--out outputs/bench/power.json] [--problems 60]
        [--scalings physical,column,component,raw] [--shapes mixed,noise] [--demos 5,15]

Planted problems shaped like the world's (:mod:`skillprior.ssvs.power`: M = 27, K + 1 = 5,
3 relevant features moving the goal one-for-one, shape columns partly driven by them and partly
noise, or pure noise) at N = 5 and N = 15 demos, a flat prior c = 0.1 on every feature, SSVS at
the paper's hyperparameters and budget (``select_features`` defaults: collapsed kernel, 200 +
1000 sweeps, 4 chains). For each (shape, N, scaling): the mean posterior − prior over the
relevant and over the irrelevant features, recall and false-positive rate of the majority vote,
and whether the two requirements hold (N = 5: relevant gain on irrelevant; N = 15: recall ≥ 0.5
with FPR < 2 %). Writes the JSON atomically and prints it as the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from skillprior.runs.machine import load_average, machine_stamp
from skillprior.ssvs import select_features
from skillprior.ssvs.power import SHAPES, planted_problems, power_figures
from skillprior.ssvs.preprocess import DEFAULT_SCALING, SCALINGS


def run_cell(shape, n_demos, scaling, n_problems, prior_c, seed):
    """Figures of one (shape, N, scaling) cell; the same planted problems for every scaling."""
    planted = planted_problems(n_problems, n_demos, shape=shape, seed=seed)
    prior = np.full(planted.relevant.shape, prior_c)
    start = time.perf_counter()
    res = select_features(planted.phi, planted.w_target, prior, scaling=scaling, seed=seed)
    seconds = time.perf_counter() - start
    figures = power_figures(res.inclusion_prob.numpy(), res.selected.numpy(), planted.relevant,
                            prior)
    figures["seconds"] = seconds
    return figures


def requirements(cells, shape="mixed", scaling=DEFAULT_SCALING):
    """The issue's two requirements on the shipped default (None where a cell was not run)."""
    n5 = cells.get(f"{shape}/N5/{scaling}")
    n15 = cells.get(f"{shape}/N15/{scaling}")
    return {
        "N5_relevant_gain_on_irrelevant": None if n5 is None else bool(
            n5["relevant_minus_prior"] > n5["irrelevant_minus_prior"]),
        "N15_recall_at_least_half_with_fpr_below_2pct": None if n15 is None else bool(
            n15["recall"] >= 0.5 and n15["false_positive_rate"] < 0.02),
    }


def write_atomic(path: Path, payload: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(payload, f, indent=1)
    os.replace(tmp, path)


def _csv(text, allowed=None, cast=str):
    items = [cast(t) for t in text.split(",") if t]
    if allowed is not None:
        bad = [t for t in items if t not in allowed]
        if bad:
            raise SystemExit(f"unknown value(s) {bad}; choose from {list(allowed)}")
    return items


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="outputs/bench/power.json")
    parser.add_argument("--problems", type=int, default=60, help="planted problems per cell")
    parser.add_argument("--scalings", default=",".join(SCALINGS))
    parser.add_argument("--shapes", default=",".join(SHAPES))
    parser.add_argument("--demos", default="5,15")
    parser.add_argument("--prior", type=float, default=0.1, help="flat prior c")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    scalings = _csv(args.scalings, SCALINGS)
    shapes = _csv(args.shapes, SHAPES)
    demos = _csv(args.demos, cast=int)

    result = {
        "command": "scripts/bench_power.py " + " ".join(argv if argv is not None else
                                                        os.sys.argv[1:]),
        **machine_stamp(),
        "settings": {"problems_per_cell": args.problems, "prior": args.prior, "seed": args.seed,
                     "M": 27, "K1": 5, "n_relevant": 3, "default_scaling": DEFAULT_SCALING,
                     "ssvs": "select_features defaults (collapsed, 200 + 1000 sweeps, 4 chains, "
                             "s_hat 0.15, slab_ratio 50, a = b = 5)"},
        "cells": {},
    }
    for shape in shapes:
        for n in demos:
            for scaling in scalings:
                key = f"{shape}/N{n}/{scaling}"
                result["cells"][key] = run_cell(shape, n, scaling, args.problems, args.prior,
                                                args.seed + n)
                c = result["cells"][key]
                print(f"{key:24s} rel {c['relevant_minus_prior']:+.3f} "
                      f"irr {c['irrelevant_minus_prior']:+.3f} recall {c['recall']:.2f} "
                      f"fpr {c['false_positive_rate']:.3f} ({c['seconds']:.1f} s)", flush=True)
    result["requirements"] = {shape: requirements(result["cells"], shape) for shape in shapes}
    result["load_average_end"] = load_average()
    write_atomic(Path(args.out), result)
    print(json.dumps(result))


if __name__ == "__main__":
    main()

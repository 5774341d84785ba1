"""The decisions the paper leaves open, each option measured on the main job's task files.

    .venv/bin/python scripts/decision_tables.py --data-dir outputs/data
        [--out docs/runs/decisions] [--runs outputs/decisions] [--only default,ridge-0]
        [--force] [--planted-problems 40] [--docs]

One decision at a time, the others at their defaults, every option runs the feature-selection
and the goal-prediction experiments as the main job does (``conf/experiment/``: seed 0, 9
skills × 10 repetitions, N = 5 demos, extracted and oracle parts, ``progress=false``), with the
option's overrides (:data:`RUNS`):

- SSVS scaling of Φ and W̃: ``ssvs.scaling=`` physical (default), centimetre, column,
  component, raw;
- the meta prior's calibration: none (the experiments' ``meta`` row) against base_rate (their
  ``meta_calibrated`` row), both in the default run;
- the IRLS ridge: ``priors.meta.ridge=`` and ``priors.meta_calibrated.ridge=`` 0, 0.001,
  0.01 (default), 0.1, 1;
- the meta prior's training set: ``priors.<meta priors>.training_set=`` paper (default) or all.

Each run's summaries go to ``<out>/<run>.json`` (small; the run folders under ``--runs`` are
git-ignored). A run whose JSON exists is skipped unless ``--force``. Beside them:
``<out>/planted.json``, the planted-feature check (:func:`planted_check`: one feature that
moves the goal one-for-one, per scaling at N = 5 and 15), ``<out>/ridge_fits.json`` (does IRLS
converge at each ridge, on every leave-task-out pool) and ``<out>/run.json`` (date, machine,
cpus). ``--docs`` then writes the tables into ``docs/decisions.md`` (:data:`DOC_BLOCKS`:
each renderer reads the committed JSON alone).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = Path("docs/runs/decisions")
PAGE = Path("docs/decisions.md")
EXPERIMENTS = ("feature_selection", "goal_prediction")
PARTS = ("extracted", "oracle")
META_PRIORS = ("meta", "meta_calibrated")
"""The experiments' two meta-prior rows (the paper's, calibration none; the calibrated one)."""
SCALINGS = ("physical", "centimetre", "column", "component", "raw")
RIDGES = ("0", "0.001", "0.01", "0.1", "1")
TRAINING_SETS = ("paper", "all")
DEFAULT = "default"


def _meta_overrides(key: str, value: str) -> list[str]:
    return [f"priors.{p}.{key}={value}" for p in META_PRIORS]


RUNS: dict[str, list[str]] = {
    DEFAULT: [],
    **{f"scaling-{s}": [f"ssvs.scaling={s}"] for s in SCALINGS if s != "physical"},
    **{f"ridge-{r}": _meta_overrides("ridge", r) for r in RIDGES if r != "0.01"},
    "training_set-all": _meta_overrides("training_set", "all"),
}
"""Run name → the experiment app's overrides of that option (beyond the main job's)."""

DECISIONS: dict[str, list[tuple[str, str]]] = {
    "scaling": [(s, DEFAULT if s == "physical" else f"scaling-{s}") for s in SCALINGS],
    "ridge": [(r, DEFAULT if r == "0.01" else f"ridge-{r}") for r in RIDGES],
    "training_set": [(t, DEFAULT if t == "paper" else f"training_set-{t}")
                     for t in TRAINING_SETS],
    "calibration": [("none", DEFAULT), ("base_rate", DEFAULT)],
}
"""Decision → [(option, the run that measures it)]."""
DEFAULT_OPTION = {"scaling": "physical", "ridge": "0.01", "training_set": "paper",
                  "calibration": "none"}
"""Each decision's default in the paper-reproduction experiments (their ``meta`` row; users'
meta prior is calibrated, ``base_rate``)."""


def experiment_overrides(run: str, experiment: str, parts: str, data_dir) -> list[str]:
    """The overrides of ``conf/experiment.yaml`` for one (run, experiment, parts): the main
    job's (as :mod:`skillprior.experiments.pipeline` passes them) plus the option's."""
    if run not in RUNS:
        raise ValueError(f"unknown run {run!r}; expected one of {sorted(RUNS)}")
    return [f"experiment={experiment}", f"parts={parts}", f"data_dir={data_dir}", "seed=0",
            "progress=false", *RUNS[run]]


def compose(overrides: list[str]):
    """``conf/experiment.yaml`` composed with ``overrides`` (Hydra's compose API)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    import skillprior.experiments.runner  # noqa: F401  (its filter of Hydra's schema notice)

    with initialize_config_module("skillprior.conf", version_base="1.3"):
        return hydra_compose(config_name="experiment", overrides=overrides)


def run_option(run: str, data_dir, runs_dir: Path) -> dict:
    """Both experiments with both kinds of parts under ``run``'s overrides: their summaries
    (``"<experiment>/<parts>"`` → the experiment's summary) and wall times."""
    from skillprior.experiments.runner import run_experiment
    from skillprior.runs.machine import load_average, machine_stamp

    stamp = machine_stamp()
    results, seconds = {}, {}
    for experiment in EXPERIMENTS:
        for parts in PARTS:
            cfg = compose(experiment_overrides(run, experiment, parts, data_dir))
            start = time.perf_counter()
            metrics, _ = run_experiment(cfg, runs_dir / run / f"{experiment}-{parts}")
            seconds[f"{experiment}/{parts}"] = round(time.perf_counter() - start, 1)
            results[f"{experiment}/{parts}"] = metrics["summary"]
    return {"run": run, "overrides": RUNS[run], "date": time.strftime("%Y-%m-%d %H:%M:%S"),
            **stamp, "load_average_end": load_average(), "seconds": seconds,
            "results": results}


# -- the planted-feature check ---------------------------------------------------------------


PLANTED_SHAPES = {
    "goal only": {"shape": "mixed", "shape_coef_sd": 0.0, "shape_noise": 0.0},
    "mixed": {"shape": "mixed"},
    "noise": {"shape": "noise"},
}
"""The planted check's shape columns (w̃_1..w̃_K): constant across the demos; partly driven by
the planted feature (b ~ N(0, 0.5²)) plus 2 cm of noise; 2 cm of noise alone."""


def planted_check(n_problems: int = 40, demos=(5, 15), scalings=SCALINGS, seed: int = 0,
                  prior: float = 0.1) -> dict:
    """Inclusion of one planted feature that explains the goal offset exactly, per scaling.

    Problems shaped like the world's (:func:`skillprior.ssvs.power.planted_problems`: M = 27
    features with spreads of 0.5–15 cm, K + 1 = 5) with ONE relevant feature and the goal
    offset w̃_0 = ±φ_j exactly (no teacher's error); the shape columns as
    :data:`PLANTED_SHAPES`; a flat prior ``prior`` on every feature; SSVS at the paper's
    settings (:func:`skillprior.ssvs.select_features` defaults). The same problems for every
    scaling. Returns, per ``<shape>/N<n>/<scaling>``, the planted feature's mean inclusion
    probability, the share of problems that select it and the other features' mean inclusion.
    """
    import numpy as np

    from skillprior.ssvs import select_features
    from skillprior.ssvs.power import planted_problems

    cells = {}
    for shape, kwargs in PLANTED_SHAPES.items():
        for n in demos:
            planted = planted_problems(n_problems, n, n_relevant=1, goal_noise=0.0,
                                       seed=seed + n, **kwargs)
            p = np.full(planted.relevant.shape, prior)
            rel = planted.relevant
            for scaling in scalings:
                res = select_features(planted.phi, planted.w_target, p, scaling=scaling,
                                      seed=seed)
                inc, sel = res.inclusion_prob.numpy(), res.selected.numpy()
                cell = cells[f"{shape}/N{n}/{scaling}"] = {
                    "planted_inclusion": float(inc[rel].mean()),
                    "planted_selected": float(sel[rel].mean()),
                    "irrelevant_inclusion": float(inc[~rel].mean()),
                }
                print(f"planted {shape}/N{n}/{scaling}: inclusion "
                      f"{cell['planted_inclusion']:.2f}", flush=True)
    return {"settings": {"problems_per_cell": n_problems, "prior": prior, "seed": seed,
                         "M": 27, "K1": 5, "n_relevant": 1, "goal_noise": 0.0,
                         "shapes": PLANTED_SHAPES,
                         "ssvs": "select_features defaults (collapsed, 200 + 1000 sweeps, "
                                 "4 chains)"},
            "cells": cells}


# -- does IRLS converge at each ridge? ----------------------------------------------------------


def ridge_fits(data_dir, seeds: int = 10) -> dict:
    """IRLS on every leave-task-out pool of each kind of parts, the paper's training set drawn
    with seeds 0..``seeds``−1 and the whole pool, at each ridge of :data:`RIDGES`: how many
    fits converged, their most iterations and the largest |θ|."""
    import torch

    from skillprior.experiments.config_files import experiment_files
    from skillprior.learn.priors import PoolCache
    from skillprior.learn.task_skills import load_skills
    from skillprior.prior import MetaPrior, select_training_set

    config = compose(experiment_overrides(DEFAULT, EXPERIMENTS[0], PARTS[0], data_dir))
    out = {}
    for parts in PARTS:
        files, _ = experiment_files({**_plain(config), "parts": parts})
        cache = PoolCache(load_skills(files, parts=parts))
        pools = {cache.skills[s].task: cache.pool(s)[0] for s in cache.skills}
        for ridge in RIDGES:
            for training_set in TRAINING_SETS:
                fits = []
                for pool in pools.values():
                    x, y = torch.as_tensor(pool.meta_features), torch.as_tensor(pool.labels)
                    sets = ([select_training_set(x, y, s) for s in range(seeds)]
                            if training_set == "paper" else [None])
                    for t in sets:
                        xx, yy = (x, y) if t is None else (t.meta_features, t.labels)
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            try:
                                m = MetaPrior().fit(xx, yy, ridge=float(ridge))
                                fits.append((bool(m.converged), int(m.n_iter),
                                             float(m.theta.abs().max())))
                            except RuntimeError:
                                fits.append((False, -1, math.inf))
                out[f"{parts}/{ridge}/{training_set}"] = {
                    "fits": len(fits), "converged": sum(f[0] for f in fits),
                    "max_iterations": max(f[1] for f in fits),
                    "max_abs_theta": max(f[2] for f in fits)}
    return {"seeds": seeds, "pools": "one per task (its skills left out), as the experiments'",
            "cells": out}


def _plain(cfg) -> dict:
    from omegaconf import OmegaConf

    return OmegaConf.to_container(cfg, resolve=True)


# -- the tables --------------------------------------------------------------------------------


def _load(archive: Path, run: str) -> dict:
    path = Path(archive) / f"{run}.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: run scripts/decision_tables.py")
    return json.loads(path.read_text())


def _both(values, fmt: str) -> str:
    """``extracted / oracle`` of one figure ("—" where absent)."""
    return " / ".join("—" if v is None else format(v, fmt) for v in values)


def _figures(run: dict, prior: str) -> dict[str, str]:
    """One prior's cells of a table row (each: extracted / oracle)."""
    fs = [run["results"][f"feature_selection/{p}"].get(prior) for p in PARTS]
    gp = [run["results"][f"goal_prediction/{p}"].get(prior) for p in PARTS]
    pct = lambda key: _both([None if s is None else 100 * s[key] for s in fs], ".1f")  # noqa: E731
    power = lambda key: _both([None if s is None else s["power"][key] for s in fs],  # noqa: E731
                              "+.3f")
    return {"precision": pct("precision"), "recall": pct("recall"),
            "accuracy": pct("accuracy"), "relevant": power("relevant_minus_prior"),
            "irrelevant": power("irrelevant_minus_prior"),
            "rmse": _both([None if s is None else s["rmse_cm"] for s in gp], ".2f")}


HEADER = ("| {option} | prior | precision (%) | recall (%) | accuracy (%) | "
          "posterior − prior, relevant | posterior − prior, irrelevant | goal RMSE (cm) |\n"
          "|---|---|---|---|---|---|---|---|")


def _row(option: str, prior: str, f: dict[str, str]) -> str:
    return (f"| {option} | {prior} | {f['precision']} | {f['recall']} | {f['accuracy']} | "
            f"{f['relevant']} | {f['irrelevant']} | {f['rmse']} |")


def _footer(default: dict) -> str:
    """What is the same on every row: selecting nothing, and the fixed selections' RMSE."""
    none = _both([100 * default["results"][f"feature_selection/{p}"]["meta"]["accuracy_none"]
                  for p in PARTS], ".1f")
    gp = {k: _both([default["results"][f"goal_prediction/{p}"][k]["rmse_cm"] for p in PARTS],
                   ".2f") for k in ("ground_truth", "all")}
    sem = _both([default["results"][f"goal_prediction/{p}"]["meta"]["rmse_cm_sem"]
                 for p in PARTS], ".2f")
    return (f"Each cell: extracted / oracle parts; 90 trials per prior (9 skills × 10 "
            f"repetitions, N = 5, seed 0). On every row, selecting nothing scores an accuracy "
            f"of {none} %, and goal prediction with the rule's features "
            f"{gp['ground_truth']} cm, with every feature {gp['all']} cm. One standard error "
            f"of a goal RMSE: about {sem} cm (the default meta row's).")


def _table(archive: Path, decision: str, priors: tuple[str, ...], label: str) -> str:
    default = _load(archive, DEFAULT)
    lines = [HEADER.format(option=label)]
    for option, run in DECISIONS[decision]:
        data = _load(archive, run)
        name = f"**{option}**" if option == DEFAULT_OPTION[decision] else option
        for prior in priors:
            lines.append(_row(name, prior, _figures(data, prior)))
    return "\n".join([*lines, "", _footer(default)])


def render_scaling(archive: Path) -> str:
    """The scaling table: every scaling × the three sampled priors, and the planted check."""
    table = _table(archive, "scaling", ("meta", "meta_calibrated", "uniform"), "scaling")
    planted = json.loads((Path(archive) / "planted.json").read_text())
    cells, s = planted["cells"], planted["settings"]
    lines = ["| shape columns | N | " + " | ".join(SCALINGS) + " |",
             "|---|---|" + "---|" * len(SCALINGS)]
    rows = dict.fromkeys(k.rsplit("/", 1)[0] for k in cells)  # in the order measured
    for key in rows:
        shape, n = key.split("/N")
        lines.append(f"| {shape} | {n} | " + " | ".join(
            f"{cells[f'{key}/{sc}']['planted_inclusion']:.2f}" for sc in SCALINGS) + " |")
    return "\n".join([
        table, "",
        "A planted feature that explains the goal exactly (scripts/decision_tables.py's "
        f"`planted_check`: {s['problems_per_cell']} problems per cell shaped like the world's, "
        f"M = {s['M']}, one feature with w̃₀ = ±φ_j, flat prior {s['prior']}, the paper's "
        "SSVS): its mean inclusion probability per scaling. Shape columns w̃₁..w̃_K: *goal "
        "only*, constant across the demos; *mixed*, partly driven by the feature "
        "(b ~ N(0, 0.5²)) plus 2 cm of noise; *noise*, 2 cm of noise alone.", "", *lines])


def render_calibration(archive: Path) -> str:
    default = _load(archive, DEFAULT)
    lines = [HEADER.format(option="calibration")]
    for option, prior in (("**none** (the paper's)", "meta"),
                          ("base_rate (what users get)", "meta_calibrated")):
        lines.append(_row(option, prior, _figures(default, prior)))
    return "\n".join([*lines, "", _footer(default)])


def render_ridge(archive: Path) -> str:
    fits = json.loads((Path(archive) / "ridge_fits.json").read_text())["cells"]
    conv = []
    for ridge in RIDGES:
        n = sum(fits[f"{p}/{ridge}/{t}"]["fits"] for p in PARTS for t in TRAINING_SETS)
        ok = sum(fits[f"{p}/{ridge}/{t}"]["converged"] for p in PARTS for t in TRAINING_SETS)
        theta = max(fits[f"{p}/{ridge}/{t}"]["max_abs_theta"] for p in PARTS
                    for t in TRAINING_SETS)
        conv.append(f"ridge {ridge}: {ok} of {n} fits converged, largest |θ| {theta:.1f}")
    return "\n".join([_table(archive, "ridge", META_PRIORS, "ridge"), "",
                      "IRLS on every leave-task-out pool (both kinds of parts; the paper's "
                      "training set drawn with 10 seeds, and the whole pool): "
                      + "; ".join(conv) + "."])


def render_training_set(archive: Path) -> str:
    return _table(archive, "training_set", META_PRIORS, "training set")


def render_run(archive: Path) -> str:
    """Where and when the tables were measured, and what each option cost."""
    runs = [_load(archive, r) for r in RUNS]
    dates = sorted(r["date"] for r in runs)
    loads = [x for r in runs for x in (r["load_average_start"][0], r["load_average_end"][0])]
    walls = [r["wall_s"] for r in runs]
    extra = {k: json.loads((Path(archive) / f"{k}.json").read_text())["wall_s"]
             for k in ("planted", "ridge_fits")}
    return (f"Measured {dates[0]} to {dates[-1]} on {runs[0]['machine']}, {runs[0]['cpus']} "
            f"CPUs, shared with other jobs (1-minute load average {min(loads):.1f} to "
            f"{max(loads):.1f}): each option's four experiments (feature selection and goal "
            f"prediction, extracted and oracle parts) took {min(walls) / 60:.1f} to "
            f"{max(walls) / 60:.1f} min, the planted check {extra['planted'] / 60:.1f} min, the "
            f"IRLS fits {extra['ridge_fits'] / 60:.1f} min.")


DOC_BLOCKS: list[tuple[Path, str, Callable[[Path], str], Path]] = [
    (PAGE, "decisions-run", render_run, OUT),
    (PAGE, "decisions-scaling", render_scaling, OUT),
    (PAGE, "decisions-calibration", render_calibration, OUT),
    (PAGE, "decisions-ridge", render_ridge, OUT),
    (PAGE, "decisions-training-set", render_training_set, OUT),
]
"""(page, block name, renderer, archive): each block between ``<!-- NAME:begin -->`` and
``<!-- NAME:end -->`` is ``renderer(archive)``, from the committed JSON alone."""


def replace_block(text: str, name: str, body: str) -> str:
    """``text`` with the block ``name``'s content replaced by ``body``."""
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f"the page needs exactly one {begin} … {end} block")
    head, rest = text.split(begin)
    return head + begin + "\n" + body.strip("\n") + "\n" + end + rest.split(end, 1)[1]


def write_docs(root: Path = ROOT) -> list[Path]:
    """Rewrite every block of :data:`DOC_BLOCKS` under ``root``; returns the pages changed."""
    from skillprior.runs.folders import write_text_atomic

    pages: dict[Path, str] = {}
    for page, name, render, archive in DOC_BLOCKS:
        text = pages.get(page) or (root / page).read_text(encoding="utf-8")
        pages[page] = replace_block(text, name, render(root / archive))
    changed = []
    for page, text in pages.items():
        if (root / page).read_text(encoding="utf-8") != text:
            write_text_atomic(root / page, text)
            changed.append(page)
    return changed


# -- the command -------------------------------------------------------------------------------


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path, default=Path("outputs/data"),
                        help="the six task files (<dir>/<task>.h5, seed 0)")
    parser.add_argument("--out", type=Path, default=OUT, help="the JSON artefacts")
    parser.add_argument("--runs", type=Path, default=Path("outputs/decisions"),
                        help="the experiments' run folders (git-ignored)")
    parser.add_argument("--only", default=None,
                        help="comma-separated runs (of: " + ", ".join(RUNS)
                             + ", planted, ridge_fits); default: all")
    parser.add_argument("--force", action="store_true", help="rerun what exists")
    parser.add_argument("--planted-problems", type=int, default=40)
    parser.add_argument("--docs", action="store_true",
                        help=f"then write the tables into {PAGE}")
    args = parser.parse_args(argv)
    steps = [*RUNS, "planted", "ridge_fits"]
    chosen = steps if args.only is None else [s for s in args.only.split(",") if s]
    unknown = sorted(set(chosen) - set(steps))
    if unknown:
        parser.error(f"--only: unknown {unknown}; choose from {steps}")
    from skillprior.learn.task_skills import loaded_once
    from skillprior.runs.folders import write_json_atomic
    from skillprior.runs.machine import machine_stamp

    begin, ran = time.perf_counter(), []
    with loaded_once():  # the task files read, and each kind of parts' skills computed, once
        for i, step in enumerate(chosen, 1):
            path = args.out / f"{step}.json"
            if path.is_file() and not args.force:
                print(f"[{i}/{len(chosen)}] {step}: {path} exists, skipped", flush=True)
                continue
            start = time.perf_counter()
            if step == "planted":
                result = planted_check(args.planted_problems)
            elif step == "ridge_fits":
                result = ridge_fits(args.data_dir)
            else:
                result = run_option(step, args.data_dir, args.runs)
            result["wall_s"] = round(time.perf_counter() - start, 1)
            if "date" not in result:
                stamp = machine_stamp()
                result.update(date=time.strftime("%Y-%m-%d %H:%M:%S"),
                              machine=stamp["machine"], cpus=stamp["cpus"])
            write_json_atomic(path, result)
            ran.append(step)
            print(f"[{i}/{len(chosen)}] {step}: {result['wall_s']:.0f} s -> {path}", flush=True)
    if ran:  # the date and machine of the latest measurement (each run's JSON has its own)
        stamp = machine_stamp()
        given = [a if a != str(args.data_dir) else "DATA"  # no machine's own paths
                 for a in (sys.argv[1:] if argv is None else argv)]
        write_json_atomic(args.out / "run.json", {
            "date": time.strftime("%Y-%m-%d %H:%M:%S"), "machine": stamp["machine"],
            "cpus": stamp["cpus"], "command": "scripts/decision_tables.py " + " ".join(given),
            "ran": ran, "data": "DATA: the main job's task files (seed 0, six tasks × 15 demos, "
                    "perceived truth-free)",
            "wall_s": round(time.perf_counter() - begin, 1)})
    if args.docs:
        for page in write_docs():
            print(f"wrote {page}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

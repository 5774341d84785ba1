"""Why does the meta prior over-select? The prior alone against SSVS, by feature group.

    python -m skillprior.apps.experiment experiment=diagnose_meta data_dir=DIR [parts=oracle]
        [experiment.repetitions=10] [seed=0] [experiment.compare_trials=trials.csv]
        [experiment.plot=false]

Runs the feature-selection benchmark's trials (:mod:`skillprior.experiments.feature_selection`:
the same config, files, skill order, random streams, priors and one SSVS batch, through
:func:`skillprior.learn.trials.run_trials`) and keeps what its trials drop: per held-out
skill, repetition, component and feature the meta prior's p(γ = 1), the SSVS posterior inclusion
probability and the vote, and the fitted θ. ``experiment.compare_trials`` checks that the
selections equal a stored run's ``trials.csv`` (same data and seed). The run directory gets
``metrics.json`` (everything below), ``trials.csv`` (one row per trial and prior: the
benchmark's selections and those of the base-rate diagnostic), ``summary.json`` (the trial
means) and ``diagnose_meta.png`` (:func:`plot`, unless ``experiment.plot=false``).

Feature groups (from the feature names, a rule fixed before any figure): object role ``held``
(o1), ``other`` (an object with an affordance part: the one acted on), ``distractor`` (an object
that is only its whole, p1); part ``whole`` (p1) or ``affordance`` (p2 …); kind ``pos`` /
``len``; ``aligned`` when the feature's axis is the component's.

Reported (``metrics.json``; the app's last stdout line is its summary, the trial means):

* ``scores``: precision / recall / accuracy of the meta prior alone (selected where p > 0.5),
  of SSVS with it (the benchmark's figure), of SSVS with the uniform prior; pooled counts over
  every trial and component, and (``trial_means``) the mean over the trials as the benchmark
  summarises;
* ``groups``: per group (and per single attribute) the pairs, relevant pairs, mean prior and
  posterior of the relevant and irrelevant ones, and the true / false positives of the prior
  alone and of SSVS, with each group's share of all false positives;
* ``false_positive_causes``: each false positive by its relevant relative in the same trial
  and component (its whole/affordance twin, its pos/len sibling, the twin's sibling, none);
* ``ranking``: the meta prior's AUC per skill (can it rank relevant above irrelevant at all?),
  its precision among the top-k (k = the skill's relevant pairs), and the same AUC of a logistic
  fit on the skill's own labels (in-sample: the best the 8 meta features can separate);
* ``twins``: the whole and affordance part of one object, same kind and axis: how far apart
  their meta features are, how often only one of the two is relevant, and how correlated their
  values are across the demos (whether the data could tell them apart);
* ``ridge_check``: the skill priors of repetition 0 refitted without the ridge (the paper's
  plain IRLS) against the default ridge's: the largest change;
* ``theta``: the fitted θ per skill (mean and std over the repetitions) with the meta
  features' names; ``data_step``: the posterior − prior shift of the pairs the prior selects;
* ``diagnostic_base_rate`` (not the paper's protocol): the meta prior with
  ``calibration="base_rate"`` (:func:`skillprior.prior.case_control_offset`: its logits moved by
  log(c / (1 − c)) − log(ȳ / (1 − ȳ)), the training set's 50 % base rate taken back to the pool's
  relevant fraction c; the same θ, the same training-set draw) through SSVS in a batch of its
  own, to show whether a calibrated prior leaves precision to the data; ``base_rate_offset``:
  the shift per skill.

Measured on the main job's task files (seed 0, 9 skills x 10 repetitions, N = 5, collapsed
SSVS, oracle and extracted parts): the committed run in ``docs/runs/diagnose_meta/``, whose
figures the experiments page shows (``scripts/experiments_page.py`` writes them from it).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch
from sklearn.metrics import roc_auc_score

from skillprior.data.skill_data import SkillData, names_by_component
from skillprior.experiments.config_files import check_task_skills, experiment_files
from skillprior.experiments.feature_selection import DEFAULT_PRIORS
from skillprior.learn.batch import ssvs_kwargs
from skillprior.learn.priors import PoolCache, fit_meta_prior, paper_specs
from skillprior.learn.scores import confusion, scores_from_counts, selection_scores
from skillprior.learn.streams import rng_for
from skillprior.learn.task_skills import load_skills, one_torch_thread
from skillprior.learn.trials import Priors, SpecPriors, Split, draw_demos, run_trials
from skillprior.names import AXES, COMPONENTS, feature_name, parse_feature_name
from skillprior.prior import MetaPrior

NAME = "diagnose_meta"
PLOT_FILE = "diagnose_meta.png"
META_NAMES = ("phi1 |p-h|^2 start", "phi2 (d_a.(p-h))^2 start", "phi3 |d_a.d| start",
              "phi4 |p-h|^2 end", "phi5 (d_a.(p-h))^2 end", "phi6 |d_a.d| end",
              "phi7 pos(+1)/len(-1)", "phi8 bias")
"""The meta features' names (:mod:`skillprior.features.meta`: ϕ1 … ϕ8)."""
ROLES = ("held", "other", "distractor")
BASE_RATE = "meta_base_rate"
"""The diagnostic's name for the meta prior with ``calibration="base_rate"``."""


def feature_groups(names: Sequence[str]) -> dict[str, np.ndarray]:
    """Group attributes of each feature name (M,): role, part, kind (str arrays), axis (int)."""
    parsed = [(f.kind, f.obj, f.part, AXES.index(f.axis))
              for f in map(parse_feature_name, names)]
    n_parts: dict[int, int] = {}
    for _, o, p, _ in parsed:
        n_parts[o] = max(n_parts.get(o, 0), p)
    role = ["held" if o == 1 else ("other" if n_parts[o] > 1 else "distractor")
            for _, o, _, _ in parsed]
    return {"role": np.array(role), "part": np.array(["whole" if p == 1 else "affordance"
                                                      for _, _, p, _ in parsed]),
            "kind": np.array([k for k, _, _, _ in parsed]),
            "axis": np.array([a for _, _, _, a in parsed]),
            "object": np.array([o for _, o, _, _ in parsed]),
            "part_index": np.array([p for _, _, p, _ in parsed])}


def auc(score: np.ndarray, label: np.ndarray) -> float | None:
    """Area under the ROC curve (scikit-learn's, ties count ½); None with one class only."""
    s, y = np.asarray(score, float).ravel(), np.asarray(label, bool).ravel()
    if y.all() or not y.any():
        return None
    return float(roc_auc_score(y, s))


def diagnosed_trials(skills: Mapping[str, SkillData], targets: Sequence[str], config: dict,
                     repetitions: int, seed: int, progress: bool = False) -> dict:
    """The benchmark's trials with their per-feature priors, posteriors and θ (module docstring).

    Returns {"trials": [learn.trials.Trial, ...] (the benchmark's: meta and uniform; ``info``
    adds ``theta`` (8,), ``base_probs`` and ``meta_fits``), "base_rate": [Trial, ...] (the
    calibrated meta prior, :data:`BASE_RATE`, in an SSVS batch of its own), "pool_c": {skill:
    c}, "offset": {skill: base-rate offset}}.
    """
    specs = paper_specs(config.get("priors") or {})
    if list(specs) != list(DEFAULT_PRIORS) or specs["meta"].kind != "meta":
        raise ValueError(f"priors: expected the benchmark's {DEFAULT_PRIORS}, got {list(specs)}")
    n_demos = int(config["experiment"]["n_demos"])
    benchmark = SpecPriors(skills, specs)
    cache = benchmark.cache
    calibrated = dataclasses.replace(specs["meta"], calibration="base_rate")
    pool_c, offsets = {}, {}

    def splits():
        for r in range(repetitions):
            for s in targets:
                sd = skills[s]
                rng = rng_for(seed, r, list(skills).index(s))
                yield Split(s, sd, draw_demos(rng, sd.n_demos, n_demos), rng, tag=r)

    def fit(split: Split) -> Priors:
        """The benchmark's priors, and beside them the meta prior's θ and its base-rate twin
        (fitted on the same training set: the benchmark's draw)."""
        s, r = split.skill, split.tag
        priors = benchmark(split)
        draw, fitted = priors.info["meta_fits"]["meta"]
        if not bool(fitted.converged):
            raise RuntimeError(f"{s}, repetition {r}: IRLS did not converge "
                               f"({int(fitted.n_iter)} iterations)")
        base_prior = fit_meta_prior(cache.pool(s)[0], draw, calibrated)
        theta = fitted.theta.numpy().copy()
        if not np.array_equal(base_prior.theta.numpy(), theta):
            raise RuntimeError(f"{s}, repetition {r}: the calibrated prior has another θ")
        with one_torch_thread():
            base_probs = base_prior.skill_prior(
                torch.as_tensor(split.data.meta[:, split.demos])).numpy()
        pool_c.setdefault(s, cache.uniform_c(s))
        offsets.setdefault(s, float(base_prior.offset))
        return Priors(priors.probs, priors.fixed,
                      {**priors.info, "theta": theta, "base_probs": base_probs})

    run = run_trials(splits(), fit, seed=seed, ssvs=config.get("ssvs"), progress=progress)
    base_probs = iter([t.info["base_probs"] for t in run.trials])
    base = run_trials((t.split for t in run.trials),
                      lambda _: Priors({BASE_RATE: next(base_probs)}),
                      seed=seed, ssvs=config.get("ssvs"), progress=progress)
    return {"trials": run.trials, "base_rate": base.trials, "pool_c": pool_c, "offset": offsets}


def _records(skills, run) -> dict[str, np.ndarray]:
    """Flat per-(trial, component, feature) arrays for the meta prior (and the others' votes)."""
    cols: dict[str, list] = {k: [] for k in (
        "skill", "rep", "comp", "feature", "label", "prior", "post", "sel", "uni_sel",
        "base_prior", "base_post", "base_sel", "role", "part", "kind", "aligned")}
    for t, bt in zip(run["trials"], run["base_rate"], strict=True):
        s, r, sd = t.split.skill, t.split.tag, t.split.data
        g = feature_groups(sd.feature_names)
        for c in range(len(COMPONENTS)):
            m = sd.n_features
            cols["skill"] += [s] * m
            cols["rep"] += [r] * m
            cols["comp"] += [c] * m
            cols["feature"] += list(sd.feature_names)
            cols["label"].append(sd.labels[c])
            cols["prior"].append(t.prior["meta"][c])
            cols["post"].append(t.inclusion_prob["meta"][c])
            cols["sel"].append(t.selected["meta"][c])
            cols["uni_sel"].append(t.selected["uniform"][c])
            cols["base_prior"].append(bt.prior[BASE_RATE][c])
            cols["base_post"].append(bt.inclusion_prob[BASE_RATE][c])
            cols["base_sel"].append(bt.selected[BASE_RATE][c])
            for k in ("role", "part", "kind"):
                cols[k].append(g[k])
            cols["aligned"].append(g["axis"] == c)
    out = {}
    for k, v in cols.items():
        out[k] = np.concatenate(v) if v and isinstance(v[0], np.ndarray) else np.array(v)
    for k in ("label", "sel", "uni_sel", "base_sel", "aligned"):
        out[k] = out[k].astype(bool)
    return out


def _scores(selected, label) -> dict:
    counts = confusion(selected, label)
    return {**counts, **{k: v for k, v in scores_from_counts(counts).items()
                         if k in ("precision", "recall", "accuracy")}}


def trial_means(rec: dict, selections: Mapping[str, np.ndarray]) -> dict:
    """Per selection mask: precision, recall, accuracy of each trial (skill, repetition; three
    components pooled, nothing selected → precision 0), averaged over the trials: the
    benchmark's summary figures."""
    keys = np.array([f"{s}/{r}" for s, r in zip(rec["skill"], rec["rep"], strict=True)])
    out = {}
    for name, sel in selections.items():
        rows = [scores_from_counts(confusion(sel[keys == k], rec["label"][keys == k]))
                for k in dict.fromkeys(keys.tolist())]
        out[name] = {m: float(np.mean([r[m] for r in rows]))
                     for m in ("precision", "recall", "accuracy")}
    return out


def _group_stats(rec: dict, mask: np.ndarray, n_fp: dict) -> dict:
    y = rec["label"][mask]
    pri, post, sel = rec["prior"][mask], rec["post"][mask], rec["sel"][mask]
    psel = pri > 0.5

    def mean(x):
        return float(x.mean()) if x.size else None

    return {"pairs": int(mask.sum()), "relevant": int(y.sum()),
            "prior_relevant": mean(pri[y]), "prior_irrelevant": mean(pri[~y]),
            "post_relevant": mean(post[y]), "post_irrelevant": mean(post[~y]),
            "prior_tp": int((psel & y).sum()), "prior_fp": int((psel & ~y).sum()),
            "ssvs_tp": int((sel & y).sum()), "ssvs_fp": int((sel & ~y).sum()),
            "share_of_prior_fp": float((psel & ~y).sum() / max(n_fp["prior"], 1)),
            "share_of_ssvs_fp": float((sel & ~y).sum() / max(n_fp["ssvs"], 1))}


def group_tables(rec: dict) -> dict:
    """Per full group (role/part/kind/aligned) and per single attribute: :func:`_group_stats`."""
    n_fp = {"prior": int(((rec["prior"] > 0.5) & ~rec["label"]).sum()),
            "ssvs": int((rec["sel"] & ~rec["label"]).sum())}
    aligned = np.where(rec["aligned"], "aligned", "across")
    attrs = {"role": rec["role"], "part": rec["part"], "kind": rec["kind"], "aligned": aligned}
    out: dict = {"by_attribute": {}, "by_group": {}}
    for name, vals in attrs.items():
        out["by_attribute"][name] = {v: _group_stats(rec, vals == v, n_fp)
                                     for v in dict.fromkeys(vals.tolist())}
    key = np.array([f"{a}/{b}/{c}/{d}" for a, b, c, d in zip(*attrs.values(), strict=True)])
    for k in sorted(set(key.tolist())):
        out["by_group"][k] = _group_stats(rec, key == k, n_fp)
    return out


def _swap_part(name: str) -> str | None:
    """The whole (p1) ↔ first affordance part (p2) twin of a feature; None for other parts."""
    f = parse_feature_name(name)
    if f.part not in (1, 2):
        return None
    return feature_name(f.kind, f.obj, 3 - f.part, f.axis)


def _swap_kind(name: str) -> str:
    """The same part and axis, the other kind (pos ↔ len)."""
    f = parse_feature_name(name)
    return feature_name("len" if f.kind == "pos" else "pos", f.obj, f.part, f.axis)


def false_positive_causes(rec: dict, selected: np.ndarray) -> dict:
    """Each false positive of ``selected`` (a mask over ``rec``'s pairs) by its nearest relevant
    relative in the same trial and component, first match wins: ``part_twin`` (the other of
    whole p1 / affordance p2 of its object, same kind and axis, is relevant), ``kind_sibling``
    (its part's other kind, same axis), ``twin_sibling`` (the twin's other kind), ``none``."""
    counts = {"part_twin": 0, "kind_sibling": 0, "twin_sibling": 0, "none": 0}
    block = np.stack([rec["rep"], rec["comp"]], axis=1)
    for s in dict.fromkeys(rec["skill"].tolist()):
        ms = rec["skill"] == s
        for r, c in {tuple(b) for b in block[ms].tolist()}:
            m = ms & (rec["rep"] == r) & (rec["comp"] == c)
            relevant = set(rec["feature"][m & rec["label"]].tolist())
            for name in rec["feature"][m & selected & ~rec["label"]].tolist():
                twin = _swap_part(name)
                if twin in relevant:
                    counts["part_twin"] += 1
                elif _swap_kind(name) in relevant:
                    counts["kind_sibling"] += 1
                elif twin is not None and _swap_kind(twin) in relevant:
                    counts["twin_sibling"] += 1
                else:
                    counts["none"] += 1
    return counts


def ranking(skills, rec: dict, run) -> dict:
    """Per skill: the meta prior's AUC and top-k precision (every trial pooled), and the
    in-sample AUC of a logistic fit on the skill's own labels and per-demo meta features."""
    out = {}
    for s in dict.fromkeys(rec["skill"].tolist()):
        m = rec["skill"] == s
        y, p = rec["label"][m], rec["prior"][m]
        topk = []
        for r in np.unique(rec["rep"][m]):
            mr = m & (rec["rep"] == r)
            k = int(rec["label"][mr].sum())
            order = np.argsort(-rec["prior"][mr], kind="stable")[:k]
            topk.append(rec["label"][mr][order].mean())
        sd = skills[s]
        x = sd.meta.reshape(-1, sd.meta.shape[-1])
        lab = np.broadcast_to(sd.labels[:, None, :], sd.meta.shape[:3]).reshape(-1)
        with one_torch_thread(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            own = MetaPrior().fit(torch.as_tensor(x), torch.as_tensor(lab))
            own_p = own(torch.as_tensor(x)).numpy()
        out[s] = {"auc": auc(p, y), "precision_at_k": float(np.mean(topk)),
                  "prior_selected_per_trial": float((p > 0.5).sum() / len(np.unique(
                      rec["rep"][m]))),
                  "relevant_per_trial": int(sd.labels.sum()),
                  "own_fit_auc": auc(own_p, lab),
                  "own_fit_precision_at_0.5": _scores(own_p > 0.5, lab)["precision"]}
    return out


def twins(skills, targets) -> dict:
    """Whole (p1) against affordance (p2) of one object, same kind and axis, every demo and
    component: meta-feature gap over the pooled std of each meta feature, and the labels."""
    gaps, corr, only_one, both, neither, n = [], [], 0, 0, 0, 0
    pooled = np.concatenate([skills[s].meta.reshape(-1, 8) for s in targets])
    scale = pooled.std(axis=0)
    for s in targets:
        sd = skills[s]
        names = list(sd.feature_names)
        for j, name in enumerate(names):
            if parse_feature_name(name).part != 1:
                continue
            twin = _swap_part(name)
            if twin not in names:
                continue
            t = names.index(twin)
            d = np.abs(sd.meta[:, :, j, :] - sd.meta[:, :, t, :])  # (3, N, 8)
            gaps.append(d.reshape(-1, 8))
            a, b = sd.phi[j], sd.phi[t]
            if a.std() > 0 and b.std() > 0:
                corr.append(abs(float(np.corrcoef(a, b)[0, 1])))
            for c in range(len(COMPONENTS)):
                a, b = bool(sd.labels[c, j]), bool(sd.labels[c, t])
                n += 1
                only_one += a != b
                both += a and b
                neither += not (a or b)
    if not gaps:
        return {"pairs": 0}
    g = np.concatenate(gaps)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(scale > 0, np.median(g, axis=0) / scale, 0.0)
    return {"pairs": n, "only_one_relevant": only_one, "both_relevant": both,
            "neither_relevant": neither,
            "median_gap_over_pooled_std": dict(zip(META_NAMES, rel.tolist(), strict=True)),
            "values_abs_corr_across_demos": {
                "n": len(corr), "median": float(np.median(corr)) if corr else None,
                "share_above_0.9": float(np.mean(np.array(corr) > 0.9)) if corr else None}}


def ridge_check(skills, run, config) -> dict:
    """Repetition 0's meta priors refitted with ridge 0 on the same training set: max |Δp|."""
    spec = paper_specs(config.get("priors") or {})["meta"]
    plain = dataclasses.replace(spec, ridge=0.0)
    cache = PoolCache(skills)
    worst, failed = 0.0, []
    for t in run["trials"]:
        r, s, demos = t.split.tag, t.split.skill, t.split.demos
        if r != 0:
            continue
        draw, _ = t.info["meta_fits"]["meta"]  # the benchmark's training-set draw
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prior = fit_meta_prior(cache.pool(s)[0], draw, plain)
        except RuntimeError as err:
            failed.append(f"{s}: {err}")
            continue
        if not bool(prior.converged):
            failed.append(f"{s}: IRLS at ridge 0 did not converge in {int(prior.n_iter)} steps")
        with one_torch_thread():
            p = prior.skill_prior(torch.as_tensor(skills[s].meta[:, demos])).numpy()
        worst = max(worst, float(np.abs(p - t.prior["meta"]).max()))
    return {"ridge": float(spec.ridge), "max_abs_prior_change_at_ridge_0": worst,
            "failed": failed}


def theta_table(run) -> dict:
    by_skill: dict[str, list] = {}
    for t in run["trials"]:
        by_skill.setdefault(t.split.skill, []).append(t.info["theta"])
    out = {}
    for s, th in by_skill.items():
        a = np.stack(th)
        out[s] = {"mean": dict(zip(META_NAMES, a.mean(0).tolist(), strict=True)),
                  "std": dict(zip(META_NAMES, a.std(0).tolist(), strict=True))}
    return out


def compare_trials(path: str | os.PathLike, skills, run) -> dict:
    """Whether our meta and uniform selections equal a stored run's ``trials.csv``."""
    stored = {}
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            stored[(row["skill"], int(row["repetition"]), row["prior"])] = json.loads(
                row["selected"])
    same, differ = 0, []
    for t in run["trials"]:
        r, s = t.split.tag, t.split.skill
        for name in DEFAULT_PRIORS:
            ours = names_by_component(t.selected[name], skills[s].feature_names)
            if stored.get((s, r, name)) == ours:
                same += 1
            else:
                differ.append(f"{s}/{r}/{name}")
    return {"file": str(path), "same": same, "differ": differ}


def diagnose(skills, targets, config, repetitions, seed, compare=None, progress=False) -> dict:
    """Everything the module docstring lists, as a JSON-ready dict."""
    run = diagnosed_trials(skills, targets, config, repetitions, seed, progress)
    rec = _records(skills, run)
    y = rec["label"]
    prior_sel = rec["prior"] > 0.5
    moved = rec["post"] - rec["prior"]
    out = {
        "settings": {"targets": list(targets), "repetitions": repetitions, "seed": seed,
                     "n_demos": int(config["experiment"]["n_demos"]),
                     "parts": config.get("parts"), "data_dir": config.get("data_dir"),
                     "ssvs": ssvs_kwargs(config.get("ssvs")),
                     "priors": config.get("priors")},
        "scores": {"meta_prior_alone": _scores(prior_sel, y), "meta_ssvs": _scores(rec["sel"], y),
                   "uniform_ssvs": _scores(rec["uni_sel"], y),
                   "ssvs_agrees_with_prior_alone": float((prior_sel == rec["sel"]).mean()),
                   "diagnostic_base_rate_prior_alone": _scores(rec["base_prior"] > 0.5, y),
                   "diagnostic_base_rate_ssvs": _scores(rec["base_sel"], y),
                   "trial_means": trial_means(rec, {
                       "meta_prior_alone": prior_sel, "meta_ssvs": rec["sel"],
                       "uniform_ssvs": rec["uni_sel"],
                       "diagnostic_base_rate_prior_alone": rec["base_prior"] > 0.5,
                       "diagnostic_base_rate_ssvs": rec["base_sel"]})},
        "data_step": {
            "prior_selected_irrelevant": {"pairs": int((prior_sel & ~y).sum()),
                                          "mean_post_minus_prior": float(moved[prior_sel & ~y]
                                                                         .mean()),
                                          "vetoed": int((prior_sel & ~y & ~rec["sel"]).sum())},
            "prior_selected_relevant": {"pairs": int((prior_sel & y).sum()),
                                        "mean_post_minus_prior": float(moved[prior_sel & y]
                                                                       .mean()),
                                        "dropped": int((prior_sel & y & ~rec["sel"]).sum())},
            "prior_rejected_relevant": {"pairs": int((~prior_sel & y).sum()),
                                        "rescued": int((~prior_sel & y & rec["sel"]).sum())},
            "diagnostic_base_rate_mean_post_minus_prior": {
                "relevant": float((rec["base_post"] - rec["base_prior"])[y].mean()),
                "irrelevant": float((rec["base_post"] - rec["base_prior"])[~y].mean())}},
        "groups": group_tables(rec),
        "false_positive_causes": {"prior_alone": false_positive_causes(rec, prior_sel),
                                  "ssvs": false_positive_causes(rec, rec["sel"])},
        "ranking": ranking(skills, rec, run),
        "twins": twins(skills, targets),
        "theta": theta_table(run),
        "ridge_check": ridge_check(skills, run, config),
        "pool_relevant_fraction": run["pool_c"],
        "base_rate_offset": run["offset"],
        "prior_by_feature": _prior_by_feature(rec),
    }
    if compare is not None:
        out["compare_trials"] = compare_trials(compare, skills, run)
    out["summary"] = out["scores"]["trial_means"]
    out["trials"] = trial_rows(run)
    return out


def trial_rows(run) -> list[dict]:
    """One row per trial and prior (the benchmark's and :data:`BASE_RATE`), as the benchmark's
    ``trials``: the demos, the scores against the ground truth and the selected features."""
    rows = []
    for t, bt in zip(run["trials"], run["base_rate"], strict=True):
        sd = t.split.data
        for name, sel in {**t.selected, BASE_RATE: bt.selected[BASE_RATE]}.items():
            rows.append({"skill": t.split.skill, "task": sd.task, "repetition": t.split.tag,
                         "prior": name, "demos": t.split.demos.tolist(),
                         **selection_scores(sel, sd.labels),
                         "selected": names_by_component(sel, sd.feature_names)})
    return rows


def _prior_by_feature(rec: dict) -> dict:
    """skill → component → feature → [mean prior, mean posterior, relevant] (over repetitions)."""
    out: dict = {}
    for s in dict.fromkeys(rec["skill"].tolist()):
        out[s] = {}
        for c, comp in enumerate(COMPONENTS):
            m = (rec["skill"] == s) & (rec["comp"] == c)
            feats = dict.fromkeys(rec["feature"][m].tolist())
            out[s][comp] = {f: [round(float(rec["prior"][m & (rec["feature"] == f)].mean()), 4),
                                round(float(rec["post"][m & (rec["feature"] == f)].mean()), 4),
                                bool(rec["label"][m & (rec["feature"] == f)][0])]
                            for f in feats}
    return out


def plot(result: dict, path: str | os.PathLike) -> Path:
    """Bars per group: mean meta prior and posterior of relevant / irrelevant pairs, and the
    false positives of the prior alone and of SSVS. Written atomically (tmp + rename)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = result["groups"]["by_group"]
    keys = [k for k in groups if groups[k]["pairs"]]
    x = np.arange(len(keys))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(13, 8), sharex=True)
    for off, field, lab in ((-0.3, "prior_relevant", "prior, relevant"),
                            (-0.1, "post_relevant", "posterior, relevant"),
                            (0.1, "prior_irrelevant", "prior, irrelevant"),
                            (0.3, "post_irrelevant", "posterior, irrelevant")):
        a1.bar(x + off, [groups[k][field] or 0.0 for k in keys], 0.2, label=lab)
    a1.axhline(0.5, color="k", lw=0.8, ls="--")
    a1.set_ylabel("mean p(γ = 1)")
    a1.legend(fontsize=8, ncol=4)
    a2.bar(x - 0.2, [groups[k]["prior_fp"] for k in keys], 0.4, label="false pos., prior > 0.5")
    a2.bar(x + 0.2, [groups[k]["ssvs_fp"] for k in keys], 0.4, label="false pos., SSVS")
    a2.plot(x, [groups[k]["relevant"] for k in keys], "k_", ms=14, label="relevant pairs")
    a2.set_ylabel("pairs (all trials)")
    a2.legend(fontsize=8)
    a2.set_xticks(x, keys, rotation=60, ha="right", fontsize=8)
    sc = result["scores"]
    fig.suptitle(f"meta prior by group (role/part/kind/axis): prior alone precision "
                 f"{sc['meta_prior_alone']['precision']:.3f}, SSVS "
                 f"{sc['meta_ssvs']['precision']:.3f}")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.stem}.{os.getpid()}.tmp.png"
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    os.replace(tmp, path)
    return path


def run_from_config(config: dict, run_dir: Path) -> dict:
    """The diagnosis from a composed ``conf/experiment.yaml`` (``experiment=diagnose_meta``):
    the benchmark's files, targets, repetitions and seed; the plot into ``run_dir``."""
    exp = config["experiment"]
    files, tasks = experiment_files(config)
    skills = load_skills(files, parts=config.get("parts", "oracle"))
    check_task_skills(skills, config)
    targets = exp.get("skills") or [s for s, d in skills.items() if d.task in tasks]
    result = {"experiment": NAME, **diagnose(
        skills, targets, config, int(exp["repetitions"]), int(config["seed"]),
        compare=exp.get("compare_trials"), progress=bool(config.get("progress", False)))}
    if exp.get("plot", True):
        plot(result, Path(run_dir) / PLOT_FILE)
        result["artefacts"] = [PLOT_FILE]
    return result

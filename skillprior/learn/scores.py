"""Scores of a feature selection against the ground truth, and their summaries.

A skill's selection is scored over its three translational components together: the 3 × M
decisions (feature j relevant for component c) are pooled into one confusion matrix
(tp, fp, fn, tn), then

* precision = tp / (tp + fp): of the selected (feature, component) pairs, the relevant share;
* recall    = tp / (tp + fn): of the relevant pairs, the selected share;
* accuracy  = (tp + tn) / (3 M);
* accuracy_none = (fp + tn) / (3 M): the accuracy of selecting NOTHING on the same trial
  (1 − the skill's relevant fraction). With ~10 % of the pairs relevant, selecting nothing
  scores ~90 %: an accuracy means little unless it is read beside this baseline (the paper's
  meta prior: 89.2 % against 90.0 % for selecting nothing, at its 9.97 % relevant).

Edge cases (the sklearn convention, ``zero_division``): **nothing selected** (tp + fp = 0) gives
precision = ``zero_division``, by default **0.0** — a selection that finds nothing is credited
with no precision, which is what the paper's low uniform-prior precision reflects (its uniform
prior mostly selects nothing); nothing relevant (tp + fn = 0, never the case for our skills)
gives recall = ``zero_division``. ``zero_division=float("nan")`` leaves them undefined instead,
and :func:`summarise` then averages over the defined ones only and reports how many were
defined (``n``). Every score dict also carries the counts, so any other convention can be
recomputed from the stored trials.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

SCORES = ("precision", "recall", "accuracy", "accuracy_none")
"""The scores every trial carries and every summary averages (``accuracy_none``: the accuracy
of selecting nothing on the same trial, the baseline to read ``accuracy`` against)."""


def confusion(selected, truth) -> dict[str, int]:
    """tp, fp, fn, tn of boolean arrays of equal shape (any shape; all entries pooled)."""
    s = np.asarray(selected, dtype=bool)
    t = np.asarray(truth, dtype=bool)
    if s.shape != t.shape:
        raise ValueError(f"selected has shape {s.shape}, truth {t.shape}")
    return {"tp": int((s & t).sum()), "fp": int((s & ~t).sum()),
            "fn": int((~s & t).sum()), "tn": int((~s & ~t).sum())}


def scores_from_counts(counts: Mapping[str, int], zero_division: float = 0.0) -> dict:
    """precision, recall, accuracy, accuracy_none (fractions) from tp, fp, fn, tn; see the
    module docstring."""
    tp, fp, fn, tn = (int(counts[k]) for k in ("tp", "fp", "fn", "tn"))
    total = tp + fp + fn + tn
    if total == 0:
        raise ValueError("no decisions to score (empty selection arrays)")
    return {
        "precision": tp / (tp + fp) if tp + fp else float(zero_division),
        "recall": tp / (tp + fn) if tp + fn else float(zero_division),
        "accuracy": (tp + tn) / total,
        "accuracy_none": (fp + tn) / total,
        "n_selected": tp + fp,
        "n_relevant": tp + fn,
        "tp": tp, "fp": fp, "fn": fn, "tn": tn,
    }


def selection_scores(selected, truth, zero_division: float = 0.0) -> dict:
    """:func:`confusion` then :func:`scores_from_counts`."""
    return scores_from_counts(confusion(selected, truth), zero_division)


def mean_std(values: Iterable[float]) -> dict:
    """mean, std (population, ddof = 0), median and n of the finite values (NaN if none)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"mean": float("nan"), "std": float("nan"), "median": float("nan"), "n": 0}
    return {"mean": float(v.mean()), "std": float(v.std()), "median": float(np.median(v)),
            "n": int(v.size)}


def summarise(trials: Sequence[Mapping], keys: Sequence[str], by: Sequence[str] = ("prior",)
              ) -> dict:
    """Nested {group values...: {key: mean_std}} over ``trials`` grouped by the ``by`` fields.

    With ``by=("prior", "skill")`` → ``{prior: {skill: {key: {mean, std, n}}}}``; a key a trial
    lacks (e.g. a fixed prior's power) counts as undefined.
    """
    groups: dict[tuple, list[Mapping]] = {}
    for t in trials:
        groups.setdefault(tuple(t[b] for b in by), []).append(t)
    out: dict = {}
    for g, rows in groups.items():
        node = out
        for v in g[:-1]:
            node = node.setdefault(v, {})
        node[g[-1]] = {k: mean_std(r.get(k) for r in rows) for k in keys}
    return out


def flat_summary(trials: Sequence[Mapping], keys: Sequence[str], by: str = "prior") -> dict:
    """{group: {key: mean, key_std: std}}: the means over all trials of each group."""
    out = {}
    for g, stats in summarise(trials, keys, (by,)).items():
        row = {}
        for k in keys:
            row[k] = stats[k]["mean"]
            row[f"{k}_std"] = stats[k]["std"]
        row["n_trials"] = max(stats[k]["n"] for k in keys)
        out[g] = row
    return out


POWER = ("relevant_minus_prior", "irrelevant_minus_prior")


def power_shift(inclusion_prob, prior, truth) -> dict[str, float]:
    """How far the data moved SSVS's posterior from its prior, on relevant and on irrelevant
    (feature, component) pairs (all entries pooled, as the scores).

    inclusion_prob, prior: p(γ = 1 | data) and p(γ = 1), truth: bool, all of one shape (e.g.
    (3, M)). Returns ``relevant_minus_prior`` = mean of (posterior − prior) over the relevant
    pairs and ``irrelevant_minus_prior`` over the others (NaN where there are none). Data that
    discriminates lifts the first above the second; with M ≈ 27 and N = 5 the paper's model can
    lower both.
    """
    post = np.asarray(inclusion_prob, dtype=float)
    pr = np.asarray(prior, dtype=float)
    t = np.asarray(truth, dtype=bool)
    if not post.shape == pr.shape == t.shape:
        raise ValueError(f"inclusion_prob {post.shape}, prior {pr.shape} and truth {t.shape} "
                         "must have one shape")
    shift = post - pr
    return {"relevant_minus_prior": float(shift[t].mean()) if t.any() else float("nan"),
            "irrelevant_minus_prior": float(shift[~t].mean()) if (~t).any() else float("nan")}

"""A curriculum (beyond the paper, its Sec. V-B's last remark): skills learned one after another,
each learned skill's selected features joining the meta prior's pool.

In repetition r the skills are learned in an order (``order``; by default a random permutation
per repetition, ``shuffle=False`` keeps the task files' order). At step k (k earlier skills):

1. N = ``n_demos`` demos of the skill are drawn;
2. the pool: the earlier skills of the OTHER tasks — never the skill's own task, i.e. its
   prep/main partner is left out even when learned before it (the paper trains on "all skills
   excluding the current skill and the corresponding prep skill"), as in the other experiments;
   each with its training demos, labelled with the features SSVS SELECTED for it
   (``labels="selected"``; ``"ground_truth"`` gives the upper bound of an oracle teacher). The
   first ``n_teacher`` skills of the order are labelled by the teacher instead (ground truth,
   as the paper's hand-labelled earlier skills): SSVS with a uniform prior selects almost
   nothing from 5 demos, so a pool of selections alone never gets its first positive
   (``n_teacher=0`` shows that cold start);
3. ``meta``: the meta prior fitted on the pool, training set as in the paper (half the
   positives, as many negatives), calibrated by default to the pool's relevant fraction
   (``meta={"calibration": "none"}``: the paper's; see
   :class:`skillprior.learn.priors.PriorSpec`). While the pool has no positive (or too few
   negatives) it falls back to the uniform prior (``fallback``);
4. ``uniform``: the baseline, c = the pool's fraction of relevant labels, as the other
   experiments' c is their pool's (``initial_c``, the paper's 9.97 %, while the pool is empty or
   has no positive);
5. SSVS selects the features (all repetitions × components × priors of step k in one batched
   call: steps depend on each other, repetitions do not).

Each trial records its pool (``pool_skills``) and its ``uniform_c``.

Reported: precision and recall (and accuracy) against the ground truth as functions of k, the
number of earlier skills (``by_n_earlier``: {prior: [{n_earlier, precision, recall, ...}]}), and
their means over all steps (``summary``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import torch
from tqdm.auto import tqdm

from skillprior.data.skill_data import SkillData, names_by_component
from skillprior.learn.batch import ssvs_kwargs
from skillprior.learn.priors import PriorSpec, clip_prob, fit_meta_prior, pool, relevant_fraction
from skillprior.learn.scores import SCORES, flat_summary, selection_scores, summarise
from skillprior.learn.streams import draw_seed, rng_for
from skillprior.learn.task_skills import check_targets, one_torch_thread
from skillprior.learn.trials import Priors, Split, draw_demos, run_trials

NAME = "curriculum"
LABELS = ("selected", "ground_truth")


def run_curriculum(
    skills: Mapping[str, SkillData],
    *,
    targets: Sequence[str] | None = None,
    order: Sequence[str] | None = None,
    shuffle: bool = True,
    labels: str = "selected",
    n_teacher: int = 1,
    n_demos: int = 5,
    repetitions: int = 10,
    seed: int = 0,
    initial_c: float = 0.0997,
    meta: Mapping | None = None,
    ssvs: Mapping | None = None,
    progress: bool = False,
) -> dict:
    """The curriculum experiment (module docstring); returns a JSON-ready dict."""
    if labels not in LABELS:
        raise ValueError(f"labels: expected one of {LABELS}, got {labels!r}")
    names = check_targets(skills, order if order is not None else targets)
    spec = PriorSpec.from_config({"kind": "meta", **dict(meta or {})})
    c0 = clip_prob(initial_c)
    orders = []
    for r in range(repetitions):
        rng = rng_for(seed, r)
        orders.append([names[i] for i in rng.permutation(len(names))] if shuffle else names)
    # per repetition: skill → (training demos, learned labels (3, M)) of the skills learned so far
    learned: list[dict[str, tuple[np.ndarray, np.ndarray]]] = [{} for _ in range(repetitions)]
    trials, ssvs_seconds = [], 0.0

    def fit(split: Split) -> Priors:
        """The step's meta and uniform priors from the earlier skills of the other tasks."""
        r, sd = split.tag, split.data
        earlier = [e for e in learned[r] if skills[e].task != sd.task]
        meta_prior, fallback, c = None, True, c0
        if earlier:
            p, _ = pool(skills, earlier, labels={e: learned[r][e][1] for e in earlier},
                        demos={e: learned[r][e][0] for e in earlier})
            n_pos = int(p.labels.sum())
            if n_pos:
                c = clip_prob(relevant_fraction([learned[r][e][1] for e in earlier]))
            if n_pos and (p.labels.size - n_pos) >= (n_pos + 1) // 2:
                meta_prior = fit_meta_prior(p, draw_seed(split.rng), spec)
                fallback = False
        if meta_prior is not None:
            with one_torch_thread():
                prior_meta = meta_prior.skill_prior(
                    torch.as_tensor(sd.meta[:, split.demos])).numpy()
        else:
            prior_meta = np.full(sd.labels.shape, c)
        return Priors({"meta": prior_meta, "uniform": np.full(sd.labels.shape, c)},
                      info={"fallback": fallback, "c": c, "earlier": earlier})

    for k in tqdm(range(len(names)), desc="curriculum: steps", disable=not progress):

        def splits(k=k):
            for r in range(repetitions):
                s = orders[r][k]
                sd = skills[s]
                rng = rng_for(seed, r, k, list(skills).index(s))
                yield Split(s, sd, draw_demos(rng, sd.n_demos, n_demos), rng, tag=r)

        run = run_trials(splits(), fit, seed=seed + 7919 * k, ssvs=ssvs)
        ssvs_seconds += run.seconds
        for t in run.trials:
            s, sd, r, demos, info = t.split.skill, t.split.data, t.split.tag, t.split.demos, t.info
            for name, sel in t.selected.items():
                trials.append({"skill": s, "task": sd.task, "repetition": r, "prior": name,
                               "n_earlier": k, "uniform_c": info["c"],
                               "pool_skills": info["earlier"],
                               "fallback": info["fallback"] if name == "meta" else None,
                               "demos": demos.tolist(), **selection_scores(sel, sd.labels),
                               "selected": names_by_component(sel, sd.feature_names)})
                if name == "meta":
                    teacher = labels == "ground_truth" or k < n_teacher
                    learned[r][s] = (demos, sd.labels if teacher else sel)

    by_k = summarise(trials, SCORES, ("prior", "n_earlier"))
    curve = {p: [{"n_earlier": k, **{m: v[m]["mean"] for m in SCORES},
                  **{f"{m}_std": v[m]["std"] for m in SCORES}} for k, v in sorted(rows.items())]
             for p, rows in by_k.items()}
    return {
        "experiment": NAME,
        "settings": {"skills": names, "shuffle": shuffle, "labels": labels,
                     "n_teacher": n_teacher, "n_demos": n_demos,
                     "repetitions": repetitions, "seed": seed, "initial_c": c0,
                     "meta": vars(spec), "ssvs": ssvs_kwargs(ssvs),
                     "ssvs_seconds": ssvs_seconds},
        "orders": orders,
        "summary": flat_summary(trials, SCORES),
        "by_n_earlier": curve,
        "per_skill": summarise(trials, SCORES, ("prior", "skill")),
        "trials": trials,
    }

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
   positives, as many negatives). While the pool has no positive (or too few negatives) it falls
   back to the uniform prior (``fallback``);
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

from skillprior.learn.core import (
    PriorSpec,
    SSVSBatch,
    clip_prob,
    draw_seed,
    fit_meta_prior,
    pool,
    relevant_fraction,
    rng_for,
    ssvs_kwargs,
)
from skillprior.learn.scores import SCORES, flat_summary, selection_scores, summarise
from skillprior.learn.task_skills import (
    SkillData,
    check_targets,
    names_by_component,
    one_torch_thread,
)
from skillprior.names import COMPONENTS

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
    for k in tqdm(range(len(names)), desc="curriculum: steps", disable=not progress):
        batch = SSVSBatch()
        cells = []
        for r in range(repetitions):
            s = orders[r][k]
            sd = skills[s]
            rng = rng_for(seed, r, k, list(skills).index(s))
            demos = np.sort(rng.choice(sd.n_demos, size=n_demos, replace=False))
            # the pool: earlier skills of the other tasks (never the skill's own task)
            earlier = [e for e in learned[r] if skills[e].task != sd.task]
            meta_prior, fallback, c = None, True, c0
            if earlier:
                p, _ = pool(skills, earlier, labels={e: learned[r][e][1] for e in earlier},
                            demos={e: learned[r][e][0] for e in earlier})
                n_pos = int(p.labels.sum())
                if n_pos:
                    c = clip_prob(relevant_fraction([learned[r][e][1] for e in earlier]))
                if n_pos and (p.labels.size - n_pos) >= (n_pos + 1) // 2:
                    meta_prior = fit_meta_prior(p, draw_seed(rng), spec)
                    fallback = False
            if meta_prior is not None:
                with one_torch_thread():
                    prior_meta = meta_prior.skill_prior(
                        torch.as_tensor(sd.meta[:, demos])).numpy()
            else:
                prior_meta = np.full(sd.labels.shape, c)
            phi = sd.phi[:, demos]
            tickets = {}
            for name, pr in (("meta", prior_meta), ("uniform", np.full(sd.labels.shape, c))):
                tickets[name] = [batch.add(phi, sd.w_target[i][demos], pr[i])
                                 for i in range(len(COMPONENTS))]
            cells.append((r, s, demos, tickets, fallback, c, earlier))
        batch.run(seed=seed + 7919 * k, **ssvs_kwargs(ssvs))
        ssvs_seconds += batch.seconds
        for r, s, demos, tickets, fallback, c, earlier in cells:
            sd = skills[s]
            for name, idx in tickets.items():
                sel = np.stack([batch.selected(i) for i in idx])
                trials.append({"skill": s, "task": sd.task, "repetition": r, "prior": name,
                               "n_earlier": k, "uniform_c": c, "pool_skills": earlier,
                               "fallback": fallback if name == "meta" else None,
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

"""Benchmark of the priors for feature selection (paper Sec. V-B, Figs. 8–10).

For each target skill and repetition r (paper: 9 skills × 10 repetitions):

1. N = ``n_demos`` (5) of the skill's demos are drawn at random;
2. the meta prior is trained on the OTHER tasks' skills — the skill itself and its prep/main
   partner are left out — with their ground-truth relevance as labels, on a training set of half
   the pool's positives and as many negatives drawn anew in every repetition; the skill's prior
   is the mean over its N demos of the per-demo priors;
3. the uniform prior's c is the fraction of relevant (feature, component) pairs among the other
   tasks' skills;
4. SSVS (200 burn-in + 1000 sweeps, all γ = 1 at the start, majority vote) selects the features
   of each of the three translational components — every skill × component × repetition × prior
   in ONE batched :func:`skillprior.ssvs.select_features` call;
5. precision, recall and accuracy against the ground truth, pooled over the three components,
   beside ``accuracy_none``, the accuracy of selecting nothing on the same trial
   (:mod:`skillprior.learn.scores`);
6. for the sampled priors, the data's power: the mean over the trials of the mean (posterior
   inclusion probability − prior probability) over the relevant and over the irrelevant
   (feature, component) pairs (:func:`~skillprior.learn.scores.power_shift`).

Every (repetition, skill) cell draws from its own generator ``default_rng([seed, r, i])``, so a
result does not depend on which other skills or repetitions run with it.

``run_feature_selection(skills, ...) -> dict`` returns the raw trials, per-skill mean ± std and
the overall summary ``{prior: {precision, recall, accuracy, accuracy_none, ..._std[, power:
{relevant_minus_prior, irrelevant_minus_prior}]}, "world": {parts_per_scene,
features_per_component, relevant_fraction, ...}}`` (fractions; ``world`` from the target skills'
data, :func:`skillprior.learn.world.world_structure`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from tqdm.auto import tqdm

from skillprior.data.skill_data import SkillData, names_by_component
from skillprior.learn.batch import ssvs_kwargs
from skillprior.learn.priors import paper_specs
from skillprior.learn.scores import (
    POWER,
    SCORES,
    flat_summary,
    mean_std,
    power_shift,
    selection_scores,
    summarise,
)
from skillprior.learn.streams import rng_for
from skillprior.learn.task_skills import check_targets
from skillprior.learn.trials import Split, draw_demos, run_spec_trials
from skillprior.learn.world import world_structure

NAME = "feature_selection"
DEFAULT_PRIORS = ("meta", "uniform")


def run_feature_selection(
    skills: Mapping[str, SkillData],
    *,
    targets: Sequence[str] | None = None,
    priors: Mapping | Sequence[str] = DEFAULT_PRIORS,
    n_demos: int = 5,
    repetitions: int = 10,
    seed: int = 0,
    ssvs: Mapping | None = None,
    zero_division: float = 0.0,
    progress: bool = False,
) -> dict:
    """The feature-selection benchmark (module docstring); returns a JSON-ready dict."""
    targets = check_targets(skills, targets)
    specs = paper_specs(priors)  # a bare "meta": the paper's

    def splits():
        jobs = [(r, s) for r in range(repetitions) for s in targets]
        for r, s in tqdm(jobs, desc="feature selection: priors", disable=not progress):
            sd = skills[s]
            if sd.n_demos < n_demos:
                raise ValueError(f"skill {s!r} has {sd.n_demos} demos, fewer than "
                                 f"n_demos={n_demos}")
            rng = rng_for(seed, r, list(skills).index(s))
            yield Split(s, sd, draw_demos(rng, sd.n_demos, n_demos), rng, tag=r)

    # the paper's priors in one SSVS batch; any other (e.g. meta_calibrated) in its own, so
    # that it leaves the paper's rows as they are without it
    run = run_spec_trials(splits, skills, specs, together=DEFAULT_PRIORS, seed=seed, ssvs=ssvs,
                          progress=progress)

    trials = []
    for t in run.trials:
        s, sd, r, demos = t.split.skill, t.split.data, t.split.tag, t.split.demos
        used_c = t.info["uniform_c"]
        for name in specs:
            sel = t.selected[name]
            shift = (power_shift(t.inclusion_prob[name], t.prior[name], sd.labels)
                     if name in t.prior else {})
            row = {"skill": s, "task": sd.task, "repetition": r, "prior": name,
                   "demos": demos.tolist(), **selection_scores(sel, sd.labels, zero_division),
                   **shift, "selected": names_by_component(sel, sd.feature_names)}
            if name in used_c:
                row["uniform_c"] = used_c[name]
            trials.append(row)

    summary = flat_summary(trials, SCORES)
    for name in [n for n, sp in specs.items() if sp.sampled]:
        rows = [t for t in trials if t["prior"] == name]
        summary[name]["power"] = {k: mean_std(t[k] for t in rows)["mean"] for k in POWER}
    summary["world"] = world_structure(skills, targets)

    return {
        "experiment": NAME,
        "settings": {"targets": targets, "priors": {k: vars(v) for k, v in specs.items()},
                     "n_demos": n_demos, "repetitions": repetitions, "seed": seed,
                     "ssvs": ssvs_kwargs(ssvs), "zero_division": zero_division,
                     "n_problems": run.n_problems, "ssvs_seconds": run.seconds},
        "skills": {s: {"task": skills[s].task, "n_features": skills[s].n_features,
                       "n_demos": skills[s].n_demos,
                       "n_relevant": int(skills[s].labels.sum()),
                       "relevant": skills[s].relevant()} for s in targets},
        "summary": summary,
        "per_skill": summarise(trials, (*SCORES, *POWER), ("prior", "skill")),
        "trials": trials,
    }

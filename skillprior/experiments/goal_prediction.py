"""Goal-state prediction (paper Sec. V-C, Fig. 11).

For each target skill and repetition r: one demo is held out for testing and N = ``n_train``
(5) of the others are drawn for training. Each method selects features from the N training
demos (the priors as in :mod:`skillprior.experiments.feature_selection`; one batched SSVS call
for all sampled ones), the selected features' weights are fitted by (minimum-norm) least squares
on the standardised Φ and W̃, and the goal of the test demo is predicted as y0 + w̃_0 with
w̃_0 = intercept + Σ_j weights_j0 φ_j (the DMP settles at y0 + w̃_0; the target fit pins
w̃_0 to the demonstrated offset). ``min_std`` (config ``experiment.min_feature_std``, 1 mm)
leaves features that barely vary across the 5 training demos out of that regression (their
standardised values are noise) and ``rtol`` (``experiment.pinv_rtol``, 0.01) truncates the
pseudo-inverse's small singular values (nearly collinear selections), see
:func:`skillprior.learn.regression.regress` — the same regression for every method;
``min_feature_std=0 pinv_rtol=null`` gives the plain least squares.

Where the large errors came from (main job of 2026-12-15 on push files from before the held
tool's model united its segments, af281d8; extracted parts: meta 3.02 cm, std 7.7; three trials
of 90 carried most of it; on the regenerated files meta's error is 2.04 cm). The meta prior
selects many features (precision 32 %), among them part sizes that barely vary across the five
training demos, and the least squares gives them weights that fit noise (−6.5, +4.9). A test
demo where such a feature jumps then moves the goal by the jump times the weight: push, test
demos 4 and 3 (67.8 and 20.3 cm): no tool-block interaction was detected there, the block's
pushed side is the whole block (len_o2_p2_x 21 cm, 1.5 ± 0.16 cm in training) and x is off by
1.2 m; place, test demo 14 (25.9 cm): the cup of object set 2, absent from training, its
extracted bottom grown up the wall (len_o1_p2_z 8.5 cm, 1.2 ± 0.2). The same place trial errs by
29 cm with oracle parts (the bottom's x/y size, 5.6 ± 0.2 cm in training, 8.9 in the test): the
method's own behaviour, not only the perception's. Neither option below is the default; both are
measured.

Unobserved features (``unobserved``, config ``experiment.unobserved_features``). With extracted
parts, a part the extraction did not find in a demo is filled in by the part matching (the
paper's "chose another part to replace the undetected parts"; where the object has no part at
all that is its rest, the whole object: in push, before af281d8, 4 of the 15 demos, where no
tool-block interaction was detected). ``"as_filled"`` (default) uses the filled values, as the
paper does; ``"impute"`` replaces each of them, in the training and the test demo alike, by the
mean of the feature's observed values over the training demos
(:meth:`skillprior.data.skill_data.SkillData.imputed`), for every method. Imputation is not the
default: a filled part often carries its position (the whole's centre is near the part's), which
the mean discards: on the fake tasks, with o2's top filled in by the whole in one place demo,
ground truth's error went from 1.06 to 6.6 cm (12 repetitions); on the main job of 2026-12-15
(extracted parts) meta 3.02 → 1.95 cm, but ground truth on cut_prep 1.78 → 3.73. Each trial
counts the test demo's unobserved features (``unobserved_test``) and those the prediction used
(``unobserved_used``).

Extrapolation (``clip_range``, config ``experiment.clip_features``; default None, the paper's
plain prediction): each feature of the test demo is clipped to [min − f·r, max + f·r] of its
values over the training demos (r = max − min, f = ``clip_range``), so a weight fitted on five
demos is applied at most f ranges beyond them; ``clipped_used`` counts the used features a trial
clipped. Not the default: it also stops a correct model from extrapolating. Main job of
2026-12-15, f = none / 0 / 1: extracted parts meta 3.02 / 1.74 / 1.81 cm, ground truth
2.06 / 1.85 / 2.04; oracle parts meta 1.78 / 1.55 / 1.46, ground truth 0.54 / 1.04 / 0.59.

The error of a trial is the RMSE over the x, y, z components between the predicted and the
demonstrated goal (the hand at the segment's end), in cm.

Methods (``priors``): ``ground_truth`` (the rule's features — the paper's human-selected ones),
``meta``, ``uniform``, ``all`` (every feature; minimum-norm least squares). Paper: 4.33, 6.34,
9.86 and 11.9 cm on average over the skills.

Per skill the mean, std and standard error of the trials' RMSE are reported; the summary is the
mean over skills and repetitions per method (``rmse_cm``), with its std and standard error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from tqdm.auto import tqdm

from skillprior.data.skill_data import SkillData, names_by_component
from skillprior.learn.batch import ssvs_kwargs
from skillprior.learn.priors import paper_specs
from skillprior.learn.regression import regress
from skillprior.learn.scores import SCORES, selection_scores, summarise
from skillprior.learn.streams import rng_for
from skillprior.learn.task_skills import check_targets
from skillprior.learn.trials import Split, draw_demos, run_spec_trials
from skillprior.names import COMPONENTS

NAME = "goal_prediction"
DEFAULT_PRIORS = ("ground_truth", "meta", "uniform", "all")
UNOBSERVED = ("as_filled", "impute")
KEYS = ("rmse_cm", *SCORES)


def _with_sem(stats: dict) -> dict:
    for v in stats.values():
        v["sem"] = v["std"] / math.sqrt(v["n"]) if v["n"] > 1 else float("nan")
    return stats


def run_goal_prediction(
    skills: Mapping[str, SkillData],
    *,
    targets: Sequence[str] | None = None,
    priors: Mapping | Sequence[str] = DEFAULT_PRIORS,
    n_train: int = 5,
    repetitions: int = 10,
    seed: int = 0,
    ssvs: Mapping | None = None,
    min_std: float = 0.0,
    rtol: float | None = None,
    unobserved: str = "as_filled",
    clip_range: float | None = None,
    progress: bool = False,
) -> dict:
    """The goal-prediction benchmark (module docstring); returns a JSON-ready dict.

    ``min_std`` (m): selected features varying less than this across the training demos are
    left out of the regression; ``rtol``: its pseudo-inverse's relative singular-value cutoff
    (:func:`skillprior.learn.regression.regress`). ``0, None`` = the paper's plain least squares.
    ``unobserved``: ``"as_filled"`` or ``"impute"``; ``clip_range``: None or f ≥ 0, the test
    features clipped to f training ranges beyond the training demos (module docstring).
    """
    if unobserved not in UNOBSERVED:
        raise ValueError(f"unobserved: expected one of {UNOBSERVED}, got {unobserved!r}")
    if clip_range is not None and (isinstance(clip_range, bool) or not isinstance(
            clip_range, int | float | np.integer | np.floating) or not np.isfinite(clip_range)
            or clip_range < 0):
        raise ValueError(f"clip_range: expected None or a finite number >= 0, got {clip_range!r}")
    targets = check_targets(skills, targets)
    specs = paper_specs(priors)  # a bare "meta": the paper's

    def splits():
        jobs = [(r, s) for r in range(repetitions) for s in targets]
        for r, s in tqdm(jobs, desc="goal prediction: priors", disable=not progress):
            sd = skills[s]
            if sd.n_demos < n_train + 1:
                raise ValueError(f"skill {s!r} has {sd.n_demos} demos; goal prediction needs "
                                 f"n_train + 1 = {n_train + 1}")
            rng = rng_for(seed, r, list(skills).index(s))
            test = int(rng.integers(sd.n_demos))
            train = draw_demos(rng, np.delete(np.arange(sd.n_demos), test), n_train)
            if unobserved == "impute":
                sd = sd.imputed(train)
            yield Split(s, sd, train, rng, tag=(r, test))

    # the paper's priors in one SSVS batch; any other (e.g. meta_calibrated) in its own, so
    # that it leaves the paper's rows as they are without it
    run = run_spec_trials(splits, skills, specs, together=DEFAULT_PRIORS, seed=seed, ssvs=ssvs,
                          progress=progress)

    trials = []
    for t in run.trials:
        s, sd, train, (r, test) = t.split.skill, t.split.data, t.split.demos, t.split.tag
        unseen = (np.zeros(sd.n_features, bool) if sd.observed is None
                  else ~sd.observed[:, test])
        phi_train = np.broadcast_to(sd.phi[:, train], (len(COMPONENTS), *sd.phi[:, train].shape))
        w_train = sd.w_target[:, train]
        for name in specs:
            sel = t.selected[name]
            # the same regression for every method (with min_std = 0 exactly SSVS's own)
            weights, intercept = regress(phi_train, w_train, sel, min_std, rtol)
            used = np.abs(weights[:, :, 0]) > 0  # (3, M)
            x = sd.phi[:, test]
            if clip_range is not None:
                lo, hi = sd.phi[:, train].min(axis=1), sd.phi[:, train].max(axis=1)
                x = np.clip(x, lo - clip_range * (hi - lo), hi + clip_range * (hi - lo))
            offset = intercept[:, 0] + x @ weights[:, :, 0].T  # (3,)
            predicted = sd.start[test] + offset
            error = predicted - sd.goal[test]
            trials.append({
                "skill": s, "task": sd.task, "repetition": r, "prior": name,
                "test_demo": test, "train_demos": train.tolist(),
                "rmse_cm": float(100.0 * np.sqrt(np.mean(error**2))),
                "n_regressed": int(used.sum()),
                "unobserved_test": int(unseen.sum()),
                "unobserved_used": int((used & unseen[None]).sum()),
                "clipped_used": int((used & (x != sd.phi[:, test])[None]).sum()),
                "error_cm": (100.0 * error).tolist(),
                **selection_scores(sel, sd.labels),
                "selected": names_by_component(sel, sd.feature_names),
            })

    per_skill = summarise(trials, KEYS, ("prior", "skill"))
    for by_skill in per_skill.values():
        for stats in by_skill.values():
            _with_sem(stats)
    overall = summarise(trials, KEYS, ("prior",))
    summary = {}
    for name, stats in overall.items():
        _with_sem(stats)
        summary[name] = {"rmse_cm": stats["rmse_cm"]["mean"],
                         "rmse_cm_std": stats["rmse_cm"]["std"],
                         "rmse_cm_sem": stats["rmse_cm"]["sem"],
                         **{k: stats[k]["mean"] for k in SCORES},
                         "n_trials": stats["rmse_cm"]["n"]}
    return {
        "experiment": NAME,
        "settings": {"targets": targets, "priors": {k: vars(v) for k, v in specs.items()},
                     "n_train": n_train, "repetitions": repetitions, "seed": seed,
                     "ssvs": ssvs_kwargs(ssvs), "min_std": min_std, "rtol": rtol,
                     "unobserved": unobserved, "clip_range": clip_range,
                     "n_problems": run.n_problems,
                     "ssvs_seconds": run.seconds},
        "skills": {s: {"task": skills[s].task, "n_features": skills[s].n_features,
                       "n_demos": skills[s].n_demos} for s in targets},
        "summary": summary,
        "per_skill": per_skill,
        "trials": trials,
    }

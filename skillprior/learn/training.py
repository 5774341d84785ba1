"""Learn the skills of a task from its demonstrations and save them as torch modules.

``train_skills(task_files, pool_files, prior, out_dir, ...)``: for every skill of the given
task files, N demos (all, or ``n_demos`` drawn with ``seed``) give Φ, the meta features and
W̃ (:mod:`skillprior.learn.task_skills`); the prior (:class:`PriorSpec`) is

* ``meta``: fitted on the ground-truth relevance of the skills of the OTHER tasks among
  ``pool_files`` (leave-task-out, training set as in the paper, drawn with ``seed``);
  ``PriorSpec("meta")`` is calibrated to the pool's relevant fraction (``calibration=
  "base_rate"``, the default for a new skill; ``calibration="none"``: the paper's);
* ``uniform``: c = those skills' fraction of relevant features (or ``prior.c``);
* ``ground_truth`` / ``all``: no sampling, the rule's features / every feature.

SSVS runs once for all skills × components; the selected features' weights (minimum-norm least
squares on standardised data; selected features that vary by less than ``min_std`` across the
demos are dropped, listed as ``dropped_near_constant``) make a :class:`skillprior.skill.Skill`
over x, y, z that is saved
to ``out_dir/<skill>/skill.pt`` (``skillprior.load_skill`` reads it) and, with ``export=True``
(:func:`train_skills`' default, so the train app writes them), as a plain torch program
``out_dir/<skill>/skill.pt2`` (:func:`skillprior.skill.export.export_plan`: one program returns
the goal offset and the executor's roll-out; ``torch.export.load`` or the ``load_skill.py``
beside it reads it without skillprior) with the plan the execution runs: the demos' mean
duration and mean orientation path (:func:`skillprior.skill.plan.plans_from_demos`). Rotations
are not learned (the paper models them with one constant feature; the orientation follows the
demos' mean path).

Returns a JSON-ready dict: per skill the saved path, the selected features per component, the
scores against the ground truth and the in-sample goal RMSE (cm); ``trials`` holds one row per
skill (as the experiments' trials) for the aggregation.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from skillprior.data import TaskData
from skillprior.data.affordance import gt_part_names
from skillprior.data.skill_data import SkillData, names_by_component
from skillprior.learn.batch import ssvs_kwargs
from skillprior.learn.priors import PriorSpec
from skillprior.learn.regression import regress, varying
from skillprior.learn.scores import SCORES, flat_summary, selection_scores
from skillprior.learn.streams import rng_for
from skillprior.learn.task_skills import load_skills, read_task_file
from skillprior.learn.trials import SpecPriors, Split, draw_demos, run_trials
from skillprior.names import COMPONENTS
from skillprior.skill import Skill
from skillprior.skill.export import export_plan
from skillprior.skill.plan import SkillPlan, plans_from_demos

NAME = "train"
SKILL_FILE = "skill.pt"
PROGRAM_FILE = "skill.pt2"


def _is_int(v) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)


def _check_options(skills: Mapping, targets: Sequence[str], n_demos, seed, min_std,
                   rtol) -> None:
    """``ValueError`` naming the argument, before any sampling starts."""
    if isinstance(targets, str) or not all(isinstance(t, str) for t in targets):
        raise ValueError(f"targets must be a list of skill names, got {targets!r}")
    unknown = [t for t in targets if t not in skills]
    if unknown or not targets:
        raise ValueError(f"targets: unknown skills {unknown} (or none given); the loaded "
                         f"skills are {list(skills)}")
    if n_demos is not None and (not _is_int(n_demos) or n_demos < 1):
        raise ValueError(f"n_demos must be an integer >= 1 or None, got {n_demos!r}")
    short = {t: skills[t].n_demos for t in targets if n_demos is not None
             and skills[t].n_demos < n_demos}
    if short:  # was: silently every demo there is
        raise ValueError(f"n_demos={n_demos} is more than the task files hold (demos per "
                         f"skill: {short}); give at most {min(short.values())}, or null for all")
    if not _is_int(seed) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    for name, v, allow_none in (("min_std", min_std, False), ("rtol", rtol, True)):
        if v is None and allow_none:
            continue
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) \
                or not np.isfinite(v) or v < 0:
            raise ValueError(f"{name} must be a finite number >= 0{' or None' * allow_none}, "
                             f"got {v!r}")


def train_from_skills(skills: Mapping[str, SkillData], targets: Sequence[str], prior: PriorSpec,
                      out_dir: str | os.PathLike, *, n_demos: int | None = None, seed: int = 0,
                      ssvs: Mapping | None = None, prior_name: str | None = None,
                      min_std: float = 0.0, rtol: float | None = None,
                      progress: bool = False, export: bool = False,
                      task_data: Mapping[str, TaskData] | None = None) -> dict:
    """Train ``targets`` (skills of ``skills``; the others form the prior's pool).

    ``export``: also write each skill as ``<skill>/skill.pt2`` (a ``torch.export`` program,
    a few seconds per skill), listed as the row's ``program`` and after the ``skill.pt`` files
    in ``artefacts``; its plan is :func:`plans_from_demos` of the skill's ``task_data`` (task →
    TaskData), or without it the demos' mean duration and a constant orientation.

    ``min_std`` (m): selected features varying less than this across the training demos are
    left out of the skill (their weights would fit noise); ``rtol``: the regression's
    pseudo-inverse cutoff (:func:`skillprior.learn.regression.regress`); 0 / None: plain LS.
    """
    if not isinstance(export, bool):
        raise ValueError(f"export must be a bool, got {export!r}")
    _check_options(skills, targets, n_demos, seed, min_std, rtol)
    out_dir = Path(out_dir)
    name = prior_name or prior.kind

    def splits():
        for s in targets:
            sd = skills[s]
            if prior.kind in ("meta", "uniform") and prior.c is None and not any(
                    d.task != sd.task for d in skills.values()):
                raise ValueError(f"prior {prior.kind!r} for skill {s!r} needs the skills of "
                                 "other tasks (pool_tasks) to learn from; none were loaded")
            rng = rng_for(seed, list(skills).index(s))
            if n_demos is None or n_demos >= sd.n_demos:
                demos = np.arange(sd.n_demos)
            else:
                demos = draw_demos(rng, sd.n_demos, n_demos)
            yield Split(s, sd, demos, rng)

    run = run_trials(splits(), SpecPriors(skills, {name: prior}), seed=seed, ssvs=ssvs,
                     progress=progress)

    per_skill, trials, artefacts, programs = {}, [], [], []
    for t in run.trials:
        s, sd, demos = t.split.skill, t.split.data, t.split.demos
        c = t.info["uniform_c"].get(name)
        phi = sd.phi[:, demos]
        sel = t.selected[name]
        used = sel & varying(phi, min_std)[None]
        weights, intercept = regress(np.broadcast_to(phi, (3, *phi.shape)),
                                     sd.w_target[:, demos], used, rtol=rtol)
        skill = Skill(list(sd.feature_names), list(COMPONENTS), weights.transpose(1, 0, 2),
                      intercept, used,
                      metadata={"task": sd.task, "skill": s, "prior": name, "seed": seed,
                                "demos": demos.tolist(), "parts": sd.parts})
        rel = Path(s) / SKILL_FILE
        skill.save(out_dir / rel)
        artefacts.append(str(rel))
        if export:
            program = Path(s) / PROGRAM_FILE
            data = (task_data or {}).get(sd.task)
            if data is not None:
                plan = plans_from_demos(data, {s: skill})[s]
            else:
                plan = SkillPlan(skill, float(np.mean(sd.duration)))
            # oracle parts are the file's affordance parts, so skill.json can name them
            names = None if data is None or sd.parts != "oracle" else {
                f"o{k}": parts for k, parts in enumerate(gt_part_names(data), start=1)}
            export_plan(plan, out_dir / program, part_names=names)
            programs.append(str(program))
        offset = intercept[:, 0][None] + phi.T @ weights[:, :, 0].T  # (N, 3)
        error = sd.start[demos] + offset - sd.goal[demos]
        row = {"skill": s, "task": sd.task, "prior": name, "repetition": 0,
               "demos": demos.tolist(), "path": str(rel),
               "train_rmse_cm": float(100.0 * np.sqrt(np.mean(error**2))),
               **selection_scores(sel, sd.labels),
               "selected": names_by_component(sel, sd.feature_names),
               "dropped_near_constant": names_by_component(sel & ~used, sd.feature_names)}
        if c is not None:
            row["uniform_c"] = c
        if export:
            row["program"] = programs[-1]
        trials.append(row)
        per_skill[s] = row
    return {
        "experiment": NAME,
        "settings": {"targets": list(targets), "prior": vars(prior), "n_demos": n_demos,
                     "seed": seed, "ssvs": ssvs_kwargs(ssvs), "min_std": min_std,
                     "rtol": rtol, "ssvs_seconds": run.seconds},
        "summary": flat_summary(trials, (*SCORES, "train_rmse_cm")),
        "skills": {s: row["path"] for s, row in per_skill.items()},
        "per_skill": per_skill,
        "trials": trials,
        "artefacts": artefacts + programs,
    }


def train_skills(task_files: Mapping[str, str | os.PathLike],
                 pool_files: Mapping[str, str | os.PathLike], prior: PriorSpec,
                 out_dir: str | os.PathLike, *, parts: str = "oracle", n_demos: int | None = None,
                 seed: int = 0, ssvs: Mapping | None = None, prior_name: str | None = None,
                 expected_skills: Mapping[str, Sequence[str]] | None = None,
                 min_std: float = 0.0, rtol: float | None = None,
                 progress: bool = False, export: bool = True) -> dict:
    """Load the task files (and, for a sampled prior, the pool's) and train every skill.

    ``export`` (default on): also write ``<skill>/skill.pt2`` (see :func:`train_from_skills`).

    ``expected_skills`` (task → skills, e.g. the config's) is checked against the files.
    """
    files = dict(task_files)
    if prior.kind == "meta" or (prior.kind == "uniform" and prior.c is None):  # a pool to learn
        missing = [str(p) for t, p in pool_files.items() if t not in files
                   and not Path(p).is_file()]
        if missing:
            raise FileNotFoundError(f"the prior's pool needs the task files {missing}; write "
                                    "them or shorten pool_tasks")
        files.update({t: p for t, p in pool_files.items() if t not in files})
    skills = load_skills(files, parts)
    for task, want in (expected_skills or {}).items():
        got = [s for s, d in skills.items() if d.task == task]
        if list(want) and got != list(want):
            raise ValueError(f"task {task!r}: the file holds skills {got}, expected {list(want)}")
    targets = [s for s, d in skills.items() if d.task in task_files]
    return train_from_skills(skills, targets, prior, out_dir, n_demos=n_demos, seed=seed,
                             ssvs=ssvs, prior_name=prior_name, min_std=min_std, rtol=rtol,
                             progress=progress, export=export,
                             task_data={t: read_task_file(p) for t, p in task_files.items()}
                             if export else None)

"""Self-improvement (beyond the paper): meta-prior skills refined by policy search in simulation.

The paper proposes refining executed skills by policy search. Here, for each task of the run:

1. **Learn.** Every skill is learned with the run's prior (default the meta prior) from all of
   the task's demonstrations, exactly as the execution experiment learns it
   (:func:`skillprior.learn.training.train_from_skills`; the prior's pool: the other
   tasks).
2. **Search.** The task's skills are refined in their order (a main skill is searched with its
   prep skill already refined): CMA-ES (:func:`skillprior.skill.policy_search.refine`) over the
   skill's
   goal biases (``coordinates="bias"``, the default: the goal offset's three constants) or its
   selected features' goal weights and the biases (``"selected"``), ``population`` candidates
   a generation for ``generations`` generations, step sizes by
   :func:`skillprior.skill.policy_search.goal_step_scales` (one σ moves each goal component by
   ``step`` =
   1 cm at the demos' features). Every candidate of a generation is executed in the same
   ``scenes_per_generation`` new scenes (common random numbers), drawn from seeds with their
   own spawn key (:func:`search_seed`), never a demo's or an evaluation scene's.
3. **Accept or refuse** (:func:`accept`, fixed before any run): the start and the search's
   final mean are executed once more in every search scene; the final mean replaces the start
   only if it has at least as many successes there and at least the same mean reward, else the
   skill stays as it was learned. (The search's scenes, not the held-out ones: the evaluation
   below stays untouched by every choice the search makes.) ``validation = n > 0`` runs the
   same rule on n fresh scenes instead (:func:`validation_seed`; an option added after the
   first PhysX runs, where push's mean drifted 4 cm along y, passed 3 → 4 of the 4 search
   scenes and lost 2 of 6 held-out ones: the search's own scenes are the ones it was fitted
   to).
   With ``scope="task"`` (the default) a prep skill's search and acceptance score the whole
   rest of the task: success = its own check and every later skill's (which start from its end
   state), reward = the mean of their rewards; ``scope="skill"`` scores its own check only.
   (Decided after the first PhysX push runs: the refined push_prep moved the tool from ~0.4 to
   ~1.7 cm behind the block, the middle of its own band, and push — refused, so unchanged, in
   the ``coordinates=selected`` run — then lost 2 of 6 held-out scenes. The issue asks for the
   task's success as the reward.)
4. **Evaluate.** Before (the learned skills) and after (the refined ones), on the same
   ``evaluations`` held-out scenes: those of the execution experiment
   (:func:`skillprior.experiments.execution.execution_seed`), paired. Where the rule refused
   a final mean, the unchecked means are evaluated there too (phase ``"mean"``, the summary's
   ``mean_unchecked``): what the search without the acceptance rule would have returned.

Why these rules (traced on the previous version, which lowered the kinematic replay's success
from 81.5 % to 66.7 % at its budget): its reward measured the distance of the check's numbers
to the *teacher's* in the same scene, not to the check's bands (a success away from the
teacher's numbers scored like a near-miss, flags and counts saturated at once), it searched
15–24 coordinates with 32 executions, and it returned the final mean unchecked, so a skill
that already succeeded drifted by the search's noise (one generation moves the mean by about
σ/√μ_eff ≈ 0.6 σ even when the reward says nothing) out of the checks' 1–2 cm bands.

**Reward** of one skill execution (:func:`execution_reward`, fixed before any run): a success
bonus of 2 (the margin term's range, so any success outranks any failure) times the success
(1/0), plus the mean over the check's bands (:data:`BANDS`, the limits the checks state) of the
distance d to the band's nearest edge, in units of 1 cm for lengths, 10° for angles, 0.1 for
fractions: ``min(d, 1)`` inside, ``−d / (1 + d)`` outside (bounded, yet never flat outside: a
clip at −1 left a goal 3 cm off with no gradient on the hand-built test); a flag (the cup rests
on the can, the tool touched the block) and the collision count are ±1. A failure therefore
still says how far off it was, and among successes the reward prefers the middle of the bands.
It uses only what the check reports on the simulated state, nothing of the teacher's.

The count of executions: each candidate in each search scene is one execution of the task's
skills (the whole task runs, as in the execution experiment); ``executions`` counts those the
search and the acceptance used (``population × generations × scenes_per_generation + 2 ×
generations × scenes_per_generation`` per skill, or ``+ 2 × validation``),
``evaluation_executions`` those of the before/after evaluation.

The Hydra app: ``python -m skillprior.apps.experiment experiment=refinement task=place``
(``conf/experiment/refinement.yaml``); the last stdout line is ``{"before": {...}, "after":
{...}, "executions": int, ...}``.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from skillprior.data import TaskData
from skillprior.data.skill_data import SkillData
from skillprior.experiments.config_files import task_files as config_task_files
from skillprior.experiments.execution import (
    execution_seed,
    part_map_from_demos,
    read_task_files,
    summarise,
)
from skillprior.learn.priors import PriorSpec, paper_specs
from skillprior.learn.task_skills import PARTS, task_skills
from skillprior.learn.training import PROGRAM_FILE, train_from_skills
from skillprior.names import name_key
from skillprior.sim.execute.executor import ExecutionConfig, Executor, PreparedScene, SkillOutcome
from skillprior.sim.tasks import TASK_NAMES, get_task
from skillprior.sim.tasks.outcomes import Band
from skillprior.sim.tasks.registry import resolved_tasks
from skillprior.sim.teach.demonstrator import DemonstratorConfig
from skillprior.skill import Skill, load_skill
from skillprior.skill.export import export_plan
from skillprior.skill.plan import SkillPlan, plans_from_demos
from skillprior.skill.policy_search import (
    RefineResult,
    coordinate_names,
    goal_step_scales,
    refine,
    search_coordinates,
)

log = logging.getLogger(__name__)

NAME = "refinement"
REFINE_KEY = 0x524546  # "REF": the spawn key of the search scenes (execution: "EXE")
VALIDATION_KEY = 0x56414C  # "VAL": the acceptance's fresh scenes (RefinementConfig.validation)
COORDINATES = ("selected", "bias")
SCOPES = ("task", "skill")


@dataclass(frozen=True)
class RefinementConfig:
    """The search and its evaluation (see the module docstring).

    population / generations: CMA-ES candidates per generation and generations per skill.
    scenes_per_generation: search scenes every candidate of a generation runs in.
    evaluations: held-out scenes per task for before/after. step (m): the step-size rule's goal
    step. length_unit (m) / angle_unit_deg: the reward's distance units. coordinates:
    ``bias`` (the goal's three constants; default) or ``selected`` (the selected features' goal
    weights and the biases). validation: 0 (default) — the acceptance rule runs on the search's
    own scenes; n > 0 — on n fresh scenes of their own seed key (:func:`validation_seed`).
    scope: ``task`` (default) — a skill's search and acceptance see its own outcome and those of
    the task's skills after it in the same execution; ``skill`` — its own outcome only.
    """

    population: int = 8
    generations: int = 4
    scenes_per_generation: int = 1
    evaluations: int = 6
    step: float = 0.01
    length_unit: float = 0.01
    angle_unit_deg: float = 10.0
    coordinates: str = "bias"
    validation: int = 0
    scope: str = "task"

    def __post_init__(self) -> None:
        if self.scope not in SCOPES:
            raise ValueError(f"refinement scope: expected one of {SCOPES}, got {self.scope!r}")
        if not isinstance(self.validation, int) or isinstance(self.validation, bool) \
                or self.validation < 0:
            raise ValueError(f"refinement validation must be an integer >= 0, got "
                             f"{self.validation!r}")
        for name in ("population", "generations", "scenes_per_generation", "evaluations"):
            v = getattr(self, name)
            low = 2 if name == "population" else 1
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise ValueError(f"refinement {name} must be an integer >= {low}, got {v!r}")
        for name in ("step", "length_unit", "angle_unit_deg"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v <= 0:
                raise ValueError(f"refinement {name} must be a finite number > 0, got {v!r}")
        if self.coordinates not in COORDINATES:
            raise ValueError(f"refinement coordinates: expected one of {COORDINATES}, got "
                             f"{self.coordinates!r}")

    @property
    def budget(self) -> int:
        """Candidates per skill (= executions per skill / scenes_per_generation)."""
        return self.population * self.generations

    @classmethod
    def from_mapping(cls, cfg: Mapping | None) -> RefinementConfig:
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in dict(cfg or {}).items() if k in known and v is not None})


def search_seed(seed: int, task: str, skill_index: int, generation: int, k: int) -> int:
    """The layout seed of search scene ``k`` of ``generation`` for the task's skill
    ``skill_index`` (a ``SeedSequence`` with spawn key REFINE_KEY: not an execution's or a
    demo's stream)."""
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(
        REFINE_KEY, name_key(task), int(skill_index), int(generation), int(k)))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def validation_seed(seed: int, task: str, skill_index: int, k: int) -> int:
    """The layout seed of validation scene ``k`` of the task's skill ``skill_index`` (spawn key
    VALIDATION_KEY: not a search, an execution's or a demo's stream)."""
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(
        VALIDATION_KEY, name_key(task), int(skill_index), int(k)))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def cma_seed(seed: int, task: str, skill_index: int) -> int:
    """The CMA-ES seed of one skill's search."""
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(
        REFINE_KEY, name_key(task), int(skill_index)))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


# --------------------------------------------------------------------------------------------
# Reward
# --------------------------------------------------------------------------------------------

SUCCESS_BONUS = 2.0
"""The reward's success bonus: the range of the margin term ([−1, 1]), so that every success
outranks every failure."""

def _task_bands() -> dict[str, tuple[Band, ...]]:
    out: dict[str, tuple[Band, ...]] = {}
    for name in TASK_NAMES:
        task = get_task(name)
        out.update({skill: task.check_bands(skill) for skill in task.skills})
    return out


BANDS: Mapping[str, tuple[Band, ...]] = MappingProxyType(_task_bands())
"""Skill → the bands of its check's terms, read from its task
(:meth:`~skillprior.sim.tasks.task.Task.check_bands`: the bands the task's ``success`` /
``prep_check`` judge with, so the reward and the check share one statement of each limit). A
band whose number the check did not report is skipped; a term the check names as failed
(:attr:`~skillprior.sim.tasks.outcomes.Success.failed`) that has no band still counts −1 (cut_prep's
``over_cut_region``, judged by its two centre bands). Every skill also gets
:data:`COLLISION_BAND`."""

COLLISION_BAND = Band("collisions", high=0.5, unit="count")
"""Contacts that count as collisions (the executor's ``details["collisions"]``, absent when
there are none): none allowed."""


def _edges(band: Band, details: Mapping[str, float]) -> tuple[float | None, float | None]:
    """The band's edges for ``details``; an edge whose detail the check did not report, or
    reported as not finite, is open (None)."""
    try:
        edges = band.edges(details)
    except KeyError:
        return None, None
    return tuple(None if e is None or not math.isfinite(e) else e for e in edges)


def skill_bands(skill: str) -> tuple[Band, ...]:
    """The bands of ``skill``'s check: :data:`BANDS` (the six tasks), else those of a plug-in
    task resolved in this process (:func:`skillprior.sim.tasks.resolve_task`)."""
    if skill in BANDS:
        return BANDS[skill]
    for task in resolved_tasks().values():
        if skill in task.skills and skill in task.bands:
            return tuple(task.bands[skill])
    known = {*BANDS, *(s for t in resolved_tasks().values() for s in t.bands)}
    raise ValueError(f"no success bands for skill {skill!r}; known: {sorted(known)}")


def band_margins(skill: str, details: Mapping[str, float], length_unit: float = 0.01,
                 angle_unit_deg: float = 10.0, bands: Sequence[Band] | None = None
                 ) -> dict[str, float]:
    """Per band of ``skill`` (:data:`BANDS`, and :data:`COLLISION_BAND`) whose number is in
    ``details``: the distance d to the band's nearest edge in units, as ``min(d, 1)`` inside and
    ``−d / (1 + d)`` outside (in (−1, 0): never flat, so a failure still says how far off it
    was). Units: ``length_unit`` (m) for lengths, ``angle_unit_deg`` for angles, 0.1 for
    fractions; a flag or a count is +1 inside and −1 outside. A value that is not finite (e.g.
    a blade that never came over the banana: +inf) is −1. ``bands``: instead of
    ``BANDS[skill]`` (e.g. a hand-built problem's)."""
    if bands is None:
        bands = skill_bands(skill)
    units = {"length": length_unit, "angle": angle_unit_deg, "fraction": 0.1}
    out = {}
    for band in (*bands, COLLISION_BAND):
        if band.detail == "collisions":
            out["collisions"] = -1.0 if float(details.get("collisions", 0.0)) > 0.5 else 1.0
            continue
        if band.detail not in details:
            continue
        v = float(details[band.detail])
        low, high = _edges(band, details)
        if not math.isfinite(v):
            out[band.term] = -1.0
            continue
        inside = (low is None or v >= low) and (high is None or v <= high)
        if band.unit in ("flag", "count"):
            out[band.term] = 1.0 if inside else -1.0
            continue
        edges = [abs(v - e) for e in (low, high) if e is not None]
        d = (min(edges) if edges else 0.0) / units[band.unit]
        out[band.term] = min(d, 1.0) if inside else -d / (1.0 + d)
    return out


def execution_reward(skill: str, success: bool, details: Mapping[str, float],
                     length_unit: float = 0.01, angle_unit_deg: float = 10.0,
                     bands: Sequence[Band] | None = None, failed: Sequence[str] = ()) -> float:
    """:data:`SUCCESS_BONUS` × success (1/0) + the mean of :func:`band_margins` (0 if none),
    where each name in ``failed`` (the check's failed terms) without a margin adds a −1: in
    [1, 3] for a success, in [−1, 1] for a failure."""
    m = band_margins(skill, details, length_unit, angle_unit_deg, bands)
    m.update({name: -1.0 for name in failed if name not in m})
    return SUCCESS_BONUS * float(bool(success)) + (float(np.mean(list(m.values()))) if m else 0.0)


def accept(start: Sequence[tuple[bool, float]], final: Sequence[tuple[bool, float]]) -> bool:
    """The acceptance rule: the search's final mean replaces the start only if, over the same
    scenes (pairs (success, reward) per scene, in the same order), it has at least as many
    successes and at least the same mean reward."""
    if len(start) != len(final) or not start:
        raise ValueError(f"accept: expected the same non-zero number of scenes, got "
                         f"{len(start)} and {len(final)}")
    s_ok, f_ok = sum(bool(s) for s, _ in start), sum(bool(s) for s, _ in final)
    return f_ok >= s_ok and float(np.mean([r for _, r in final])) >= float(
        np.mean([r for _, r in start]))


# --------------------------------------------------------------------------------------------
# One task
# --------------------------------------------------------------------------------------------


def _physics_steps(result) -> int:
    """PhysX steps of one execution (0 for the kinematic executor)."""
    return int(getattr(result, "physics_steps", 0) or 0)


def _outcome_row(o: SkillOutcome, cfg: RefinementConfig) -> dict[str, Any]:
    return {"skill": o.skill, "success": float(o.success), "reason": o.reason,
            "reward": execution_reward(o.skill, o.success, o.details, cfg.length_unit,
                                       cfg.angle_unit_deg,
                                       failed=getattr(o, "failed_terms", ())),
            "started_from": o.started_from, "goal_error_cm": o.goal_error_cm,
            "details": o.details}


Trials = Callable[[Sequence[Skill], int, str], list[list[tuple[bool, float]]]]
"""``trials(candidates, index, phase)`` → per scene, per candidate ``(success, reward)``: for
phases ``"search"`` and ``"acceptance"`` the scenes of generation ``index`` (every call with the
same index uses the same scenes), for ``"validation"`` validation scene ``index`` alone."""


@dataclass
class Search:
    """One skill's search and its acceptance: the chosen skill (the final mean if accepted,
    else the start), CMA-ES's result and the (success, reward) pairs of the acceptance."""

    skill: Skill
    result: RefineResult
    accepted: bool
    pairs: dict[str, list[tuple[bool, float]]]

    def as_dict(self) -> dict[str, Any]:
        return {**self.result.as_dict(), "accepted": bool(self.accepted),
                "acceptance": {name: {"successes": int(sum(s for s, _ in v)),
                                      "mean_reward": float(np.mean([r for _, r in v])),
                                      "scenes": len(v)} for name, v in self.pairs.items()}}


def search_and_accept(start: Skill, coords, scales, trials: Trials, cfg: RefinementConfig,
                      seed: int, progress: Callable[[str], None] | None = None) -> Search:
    """CMA-ES from ``start`` (``cfg.population`` × ``cfg.generations``, rewards averaged over
    a generation's scenes), then :func:`accept` on the same scenes (see the module docstring),
    or with ``cfg.validation`` on that many fresh ones. ``trials``: see :data:`Trials`; phases
    ``"search"``, ``"acceptance"`` (generation g's scenes) and ``"validation"`` (index: the
    validation scene)."""
    generation = [0]

    def reward(candidates: Sequence[Skill]) -> list[float]:
        g = generation[0]
        generation[0] += 1
        per_scene = [[r for _, r in per] for per in trials(candidates, g, "search")]
        if progress:
            progress(f"generation {g}: mean reward {np.mean(per_scene):.3f}")
        return np.mean(per_scene, axis=0).tolist()

    res = refine(start, coords, reward, seed=seed, budget=cfg.budget,
                 population=cfg.population, scales=scales, batched=True)
    pairs: dict[str, list[tuple[bool, float]]] = {"start": [], "final": []}
    blocks = [(g, "acceptance") for g in range(cfg.generations)] if not cfg.validation else \
        [(k, "validation") for k in range(cfg.validation)]
    for g, phase in blocks:
        for per in trials([start, res.skill], g, phase):
            for name, (ok, r) in zip(("start", "final"), per, strict=True):
                pairs[name].append((bool(ok), float(r)))
    accepted = accept(pairs["start"], pairs["final"])
    return Search(res.skill if accepted else start, res, accepted, pairs)


def refine_task(executor: Executor, plans: Mapping[str, SkillPlan],
                features: Mapping[str, np.ndarray], cfg: RefinementConfig, seed: int,
                progress: Callable[[str], None] | None = None
                ) -> tuple[dict[str, SkillPlan], list[dict], dict[str, dict],
                           dict[str, SkillPlan]]:
    """Refine the task's skills in order (see the module docstring).

    ``plans``: skill → the learned skill's plan; ``features``: skill → the demos' raw
    features (M, n) for the step-size rule. Returns the plans after the search (a skill whose
    final mean the acceptance rule refused keeps its start), one row per search or acceptance
    execution, per skill the search's record (:meth:`Search.as_dict` with ``executions``),
    and the plans of the searches' final means whether accepted or not (for the diagnostic
    phase ``"mean"`` of the evaluation).
    """
    task = executor.task.name
    skills = executor.task.skills
    current = dict(plans)
    rows: list[dict] = []
    records: dict[str, dict] = {}
    means: dict[str, SkillPlan] = {}
    for i, skill in enumerate(skills):
        start = current[skill].skill
        coords = search_coordinates(start, bias=True)
        if cfg.coordinates == "bias":
            coords = coords[coords[:, 0] < 0]
        scales = goal_step_scales(start, coords, features[skill], cfg.step)
        scenes: dict[tuple[str, int, int], PreparedScene] = {}  # the search's, the validation's

        def run(candidates: Sequence[Skill], g: int, phase: str, i=i, skill=skill,
                scenes=scenes) -> list[list[dict]]:
            """Per scene of generation g (or validation scene g), one row per candidate."""
            out = []
            validation = phase == "validation"
            for k in range(1 if validation else cfg.scenes_per_generation):
                key = ("validation" if validation else "search", g, k)
                if key not in scenes:
                    layout = validation_seed(seed, task, i, g) if validation else \
                        search_seed(seed, task, i, g, k)
                    scenes[key] = executor.prepare(layout, g)
                scene = scenes[key]
                per = []
                for c, cand in enumerate(candidates):
                    trial = {**current, skill: SkillPlan(cand, current[skill].duration,
                                                         current[skill].orientation)}
                    result = executor.execute(scene, trial)
                    row = {"task": task, "phase": phase, "generation": g, "candidate": c,
                           "scene": k, "seed": scene.seed, "seconds": result.seconds,
                           "physics_steps": _physics_steps(result),
                           **_outcome_row(result.outcomes[i], cfg)}
                    after = [_outcome_row(o, cfg) for o in result.outcomes[i:]]
                    scoped = after if cfg.scope == "task" else after[:1]
                    row["scope_success"] = float(all(r["success"] for r in scoped))
                    row["scope_reward"] = float(np.mean([r["reward"] for r in scoped]))
                    rows.append(row)
                    per.append(row)
                out.append(per)
            return out

        def trials(candidates, g, phase, run=run):
            return [[(bool(r["scope_success"]), float(r["scope_reward"])) for r in per]
                    for per in run(candidates, g, phase)]

        found = search_and_accept(
            start, coords, scales, trials, cfg, cma_seed(seed, task, i),
            progress=None if progress is None else (
                lambda msg, skill=skill: progress(f"{task}/{skill} {msg}")))
        accepted = found.accepted
        means[skill] = SkillPlan(found.result.skill, current[skill].duration,
                                 current[skill].orientation)
        current[skill] = SkillPlan(found.skill, current[skill].duration,
                                   current[skill].orientation)
        n_scenes = cfg.validation or cfg.generations * cfg.scenes_per_generation
        searched = found.result.evaluations * cfg.scenes_per_generation
        records[skill] = {**found.as_dict(), "search_executions": searched,
                          "executions": searched + 2 * n_scenes}
        names = ", ".join(coordinate_names(start, coords)[:4])
        say = (f"{skill}: {len(coords)} coordinates ({names}), {records[skill]['executions']} "
               f"executions, final mean {'accepted' if accepted else 'refused'} "
               f"({records[skill]['acceptance']})")
        (progress or log.info)(say)
    return current, rows, records, means


def evaluate(executor: Executor, plans: Mapping[str, Mapping[str, SkillPlan]],
             seeds: Sequence[int], cfg: RefinementConfig) -> list[dict]:
    """Execute every phase's plans (``{"before": plans, "after": plans}``) in the scenes of
    ``seeds`` (paired); one row per skill execution."""
    rows = []
    for i, s in enumerate(seeds):
        scene = executor.prepare(s, i)
        for phase, p in plans.items():
            result = executor.execute(scene, p)
            for k, o in enumerate(result.outcomes):  # the execution's steps on its first row
                rows.append({"task": executor.task.name, "phase": phase, "execution": i,
                             "seed": scene.seed, "objects": scene.describe()["objects"],
                             "seconds": result.seconds,
                             "physics_steps": _physics_steps(result) if k == 0 else 0,
                             **_outcome_row(o, cfg)})
    return rows


# --------------------------------------------------------------------------------------------
# The experiment
# --------------------------------------------------------------------------------------------


def _learn(task_files: Mapping[str, Path], pool_files: Mapping[str, Path], spec: PriorSpec,
           name: str, out_dir: Path, *, parts: str, n_demos, seed: int, ssvs, min_std: float,
           rtol, progress: bool) -> tuple[dict[str, TaskData], dict[str, Skill],
                                          dict[str, np.ndarray], dict[str, dict], list[str]]:
    """The execution experiment's training: task data, learned skills, the demos' features
    per skill, the training rows and the saved skills (relative to ``out_dir``)."""
    data = read_task_files(task_files, pool_files if spec.sampled else None)
    skills: dict[str, SkillData] = {}
    for d in data.values():
        skills.update(task_skills(d, parts))
    targets = [s for t in task_files for s in data[t].skills]
    where = out_dir / "skills" / name
    res = train_from_skills(skills, targets, spec, where, n_demos=n_demos, seed=seed, ssvs=ssvs,
                            prior_name=name, min_std=min_std, rtol=rtol, progress=progress)
    learned = {s: load_skill(where / p) for s, p in res["skills"].items()}
    features = {s: skills[s].phi[:, res["per_skill"][s]["demos"]] for s in targets}
    trained = {s: {k: row[k] for k in ("precision", "recall", "train_rmse_cm", "selected")}
               for s, row in res["per_skill"].items()}
    saved = [str((where / p).relative_to(out_dir)) for p in res["skills"].values()]
    return data, learned, features, trained, saved


def _median_seconds(rows: Sequence[Mapping]) -> float | None:
    """The median wall time of one execution of a task's skills (search and evaluation)."""
    seen = {}
    for r in rows:  # an evaluation execution has one row per skill with the same seconds
        seen[(r["task"], r["phase"], r.get("generation"), r.get("candidate"), r.get("scene"),
              r.get("execution"))] = r["seconds"]
    return float(np.median(list(seen.values()))) if seen else None


def _rates(rows: Sequence[Mapping], skills: Sequence[str]) -> dict[str, float | None]:
    return summarise(rows, skills)["success"] if rows else {}


def _mean_reward(rows: Sequence[Mapping], skills: Sequence[str]) -> dict[str, float | None]:
    out = {"overall": float(np.mean([r["reward"] for r in rows])) if rows else None}
    for s in skills:
        v = [r["reward"] for r in rows if r["skill"] == s]
        out[s] = float(np.mean(v)) if v else None
    return out


def run_refinement(task_files: Mapping[str, str | os.PathLike],
                   pool_files: Mapping[str, str | os.PathLike] | None,
                   prior: tuple[str, PriorSpec | Mapping | str], out_dir: str | os.PathLike, *,
                   parts: str = "oracle", n_demos: int | None = None, seed: int = 0,
                   ssvs: Mapping | None = None, min_std: float = 0.0, rtol: float | None = None,
                   config: ExecutionConfig | None = None,
                   refinement: RefinementConfig | None = None,
                   demonstrator: DemonstratorConfig | None = None,
                   progress: bool = False) -> dict[str, Any]:
    """Learn, refine and evaluate the skills of ``task_files`` (see the module docstring).

    ``prior``: (name, spec) the skills are learned with. Writes the learned skills
    (``skills/<name>/<skill>/skill.pt``) and the refined ones (``skills/refined/...``), each
    also as ``skill.pt2`` with its plan (:func:`skillprior.skill.export.export_plan`).
    """
    if parts not in PARTS:
        raise ValueError(f"parts: expected one of {PARTS}, got {parts!r}")
    config = config or ExecutionConfig()
    refinement = refinement or RefinementConfig()
    out_dir = Path(out_dir)
    name, spec = prior
    spec = spec if isinstance(spec, PriorSpec) else paper_specs({name: spec})[name]
    tic = time.perf_counter()
    data, learned, features, trained, artefacts = _learn(
        {t: Path(p) for t, p in task_files.items()},
        {t: Path(p) for t, p in (pool_files or {}).items()}, spec, name, out_dir, parts=parts,
        n_demos=n_demos, seed=seed, ssvs=ssvs, min_std=min_std, rtol=rtol, progress=progress)
    train_s = time.perf_counter() - tic

    def say(msg: str) -> None:
        log.info(msg)
        if progress:
            print(msg, file=sys.stderr, flush=True)

    rows: list[dict] = []
    records: dict[str, dict] = {}
    for t in task_files:
        d = data[t]
        before = plans_from_demos(d, {s: learned[s] for s in d.skills})
        part_map = part_map_from_demos(d) if parts == "extracted" else None
        executor = Executor(t, config, demonstrator, part_map)
        demo_seeds = {int(x.seed) for x in d.demos}
        held_out = [execution_seed(seed, t, i) for i in range(refinement.evaluations)]
        search = {search_seed(seed, t, i, g, k) for i in range(len(d.skills))
                  for g in range(refinement.generations)
                  for k in range(refinement.scenes_per_generation)}
        search |= {validation_seed(seed, t, i, k) for i in range(len(d.skills))
                   for k in range(refinement.validation)}
        if search & (demo_seeds | set(held_out)) or set(held_out) & demo_seeds:
            raise RuntimeError(f"{t}: a search, validation, evaluation and demo seed coincide")
        after, search_rows, rec, means = refine_task(
            executor, before, {s: features[s] for s in d.skills}, refinement, seed,
            progress=say)
        rows += search_rows
        records.update(rec)
        for s in d.skills:
            path = Path("skills") / "refined" / s / "skill.pt"
            after[s].skill.save(out_dir / path)
            artefacts.append(str(path))
            for phase, plan in (("refined", after[s]), (name, before[s])):
                program = Path("skills") / phase / s / PROGRAM_FILE
                export_plan(plan, out_dir / program, settle=config.settle,
                            rate_hz=config.rate_hz, part_names=executor.task.task_part_names
                            if parts == "oracle" else None)
                artefacts.append(str(program))
        phases = {"before": before, "after": after}
        if not all(rec[s]["accepted"] for s in d.skills):  # a diagnostic: the unchecked means
            phases["mean"] = means
        rows += evaluate(executor, phases, held_out, refinement)
        say(f"{t}: " + ", ".join(
            f"{s} {_rates([r for r in rows if r['phase'] == ph and r['task'] == t], [s])[s]:.2f}"
            f" ({ph})" for s in d.skills for ph in ("before", "after")))

    targets = [s for t in task_files for s in data[t].skills]
    phase = {ph: [r for r in rows if r["phase"] == ph]
             for ph in ("before", "after", "mean", "search", "acceptance", "validation")}
    executions = sum(rec["executions"] for rec in records.values())
    summary = {
        "before": _rates(phase["before"], targets),
        "after": _rates(phase["after"], targets),
        "mean_unchecked": _rates(phase["mean"], targets),
        "reward_before": _mean_reward(phase["before"], targets),
        "reward_after": _mean_reward(phase["after"], targets),
        "executions": int(executions),
        "executions_per_skill": {s: int(records[s]["executions"]) for s in targets},
        "accepted": {s: bool(records[s]["accepted"]) for s in targets},
        "evaluation_executions": len({(r["task"], r["phase"], r["execution"]) for r in
                                      phase["before"] + phase["after"] + phase["mean"]}),
        "physics_steps": int(sum(r.get("physics_steps", 0) for r in rows)),
        "seconds_per_execution": _median_seconds(rows),
        "prior": name,
        "population": refinement.population,
        "generations": refinement.generations,
        "coordinates": refinement.coordinates,
        "validation": refinement.validation,
        "scope": refinement.scope,
    }
    trials = [{k: v for k, v in r.items() if k != "details"} | {"prior": name,
                                                                "repetition": 0}
              for r in phase["before"] + phase["after"] + phase["mean"]]
    return {
        "experiment": NAME,
        "settings": {"tasks": list(task_files), "prior": {name: vars(spec)}, "parts": parts,
                     "n_demos": n_demos, "seed": seed, "execution": asdict(config),
                     "refinement": asdict(refinement), "train_seconds": train_s,
                     "seconds": time.perf_counter() - tic - train_s},
        "summary": summary,
        "per_skill": {s: {"before": summary["before"].get(s), "after": summary["after"].get(s),
                          "reward_before": summary["reward_before"][s],
                          "reward_after": summary["reward_after"][s],
                          "executions": records[s]["executions"],
                          "accepted": records[s]["accepted"], **trained.get(s, {}),
                          "search": records[s]} for s in targets},
        "search_trials": phase["search"] + phase["acceptance"] + phase["validation"],
        "evaluation_trials": phase["before"] + phase["after"] + phase["mean"],
        "trials": trials,
        "artefacts": artefacts,
    }


def run_from_config(config: Mapping, run_dir: str | os.PathLike) -> dict[str, Any]:
    """:func:`run_refinement` from a composed ``conf/experiment.yaml`` with
    ``experiment=refinement`` (plain containers); the prior is ``priors[experiment.prior]``."""
    exp = dict(config["experiment"])
    pool_dir = Path(exp.get("pool_dir") or config["data_dir"])
    pool = {t: str(pool_dir / f"{t}.h5") for t in exp.get("pool_tasks") or []}
    priors = dict(config.get("priors") or {})
    name = exp.get("prior") or next(iter(priors), None)
    if name not in priors:
        raise ValueError(f"experiment.prior: {name!r} is not among the composed priors "
                         f"{list(priors)}")
    demo = exp.get("demonstrator")
    return run_refinement(
        config_task_files(config), pool, (name, priors[name]), run_dir,
        parts=config.get("parts", "oracle"), n_demos=exp.get("n_demos"),
        seed=int(config["seed"]), ssvs=config.get("ssvs"),
        min_std=float(exp.get("min_feature_std") or 0.0),
        rtol=None if exp.get("pinv_rtol") is None else float(exp["pinv_rtol"]),
        config=ExecutionConfig.from_mapping(exp),
        refinement=RefinementConfig.from_mapping(exp.get("refinement")),
        demonstrator=DemonstratorConfig(**dict(demo)) if demo else None,
        progress=bool(config.get("progress", False)))

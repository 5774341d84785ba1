"""Self-improvement (beyond the paper): meta-prior skills refined by policy search in simulation.

The paper proposes refining executed skills by policy search. Here, for each task of the run:

1. **Learn.** Every skill is learned with the run's prior (default the meta prior) from all of
   the task's demonstrations, exactly as the execution experiment learns it
   (:func:`skillprior.experiments.training.train_from_skills`; the prior's pool: the other
   tasks).
2. **Search.** The task's skills are refined in their order (a main skill is searched with its
   prep skill already refined): CMA-ES (:func:`skillprior.refine.refine`) over the skill's
   selected goal weights and biases (``coordinates="selected"``; ``"bias"``: the three biases
   only), ``population`` candidates a generation for ``generations`` generations, step sizes by
   :func:`skillprior.refine.goal_step_scales` (one σ moves each goal component by ``step`` =
   1 cm at the demos' features). Every candidate of a generation is executed in the same
   ``scenes_per_generation`` new scenes (common random numbers), drawn from seeds with their
   own spawn key (:func:`search_seed`), never a demo's or an evaluation scene's.
3. **Evaluate.** Before (the learned skills) and after (the refined ones), on the same
   ``evaluations`` held-out scenes: those of the execution experiment
   (:func:`skillprior.experiments.execution.execution_seed`), paired.

**Reward** of one skill execution (:func:`execution_reward`, fixed before any run): the
success (1/0) minus the mean over its check's distance terms. A term compares a number of the
check's details (:class:`~skillprior.sim.tasks.base.Success`) with the same number for the
teacher's run in the same scene (its noise-free rule; every scene is one the teacher solves):
``d / (d + u)`` with ``d = |value − teacher's|``, ``u`` = 1 cm for lengths, 10° for details
named ``*_deg``; a flag that differs gives ≈ 1. Terms lie in [0, 1), so a success with the
teacher's numbers scores ≈ 1, a failure far off ≈ −1. Details only one side has (e.g. the
collision count) are not terms.

The count of executions: each candidate in each search scene is one execution of the task's
skills (the whole task runs, as in the execution experiment); ``executions`` counts those the
search used, ``evaluation_executions`` those of the before/after evaluation.

The Hydra app: ``python -m skillprior.experiment experiment=refinement task=place``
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
from typing import Any

import numpy as np

from skillprior.experiments.core import PriorSpec, prior_specs
from skillprior.experiments.data import PARTS, SkillData, task_skills
from skillprior.experiments.execution import (
    execution_seed,
    part_map_from_demos,
    read_task_files,
    summarise,
)
from skillprior.experiments.inputs import task_files as config_task_files
from skillprior.experiments.training import train_from_skills
from skillprior.refine import (
    coordinate_names,
    goal_step_scales,
    refine,
    search_coordinates,
)
from skillprior.sim.dataset import TaskData
from skillprior.sim.demonstrator import DemonstratorConfig
from skillprior.sim.executor import ExecutionConfig, Executor, PreparedScene, SkillOutcome, stitch
from skillprior.sim.tasks import TASK_NAMES
from skillprior.skill import Skill, load_skill
from skillprior.skill_plan import SkillPlan, plans_from_demos

log = logging.getLogger(__name__)

NAME = "refinement"
REFINE_KEY = 0x524546  # "REF": the spawn key of the search scenes (execution: "EXE")
COORDINATES = ("selected", "bias")


@dataclass(frozen=True)
class RefinementConfig:
    """The search and its evaluation (see the module docstring).

    population / generations: CMA-ES candidates per generation and generations per skill.
    scenes_per_generation: search scenes every candidate of a generation runs in.
    evaluations: held-out scenes per task for before/after. step (m): the step-size rule's goal
    step. length_unit (m) / angle_unit_deg: the reward's distance units. coordinates:
    ``selected`` (the selected features' goal weights and the biases) or ``bias``.
    """

    population: int = 8
    generations: int = 4
    scenes_per_generation: int = 1
    evaluations: int = 6
    step: float = 0.01
    length_unit: float = 0.01
    angle_unit_deg: float = 10.0
    coordinates: str = "selected"

    def __post_init__(self) -> None:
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
        REFINE_KEY, TASK_NAMES.index(task), int(skill_index), int(generation), int(k)))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def cma_seed(seed: int, task: str, skill_index: int) -> int:
    """The CMA-ES seed of one skill's search."""
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(
        REFINE_KEY, TASK_NAMES.index(task), int(skill_index)))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


# --------------------------------------------------------------------------------------------
# Reward
# --------------------------------------------------------------------------------------------


def distance_terms(details: Mapping[str, float], reference: Mapping[str, float],
                   length_unit: float = 0.01, angle_unit_deg: float = 10.0) -> dict[str, float]:
    """Per detail both sides have: ``d / (d + u)``, d = |value − reference| (see the module
    docstring); 1 where exactly one side is not finite, 0 where both are the same."""
    out = {}
    for key in sorted(set(details) & set(reference)):
        a, b = float(details[key]), float(reference[key])
        u = angle_unit_deg if key.endswith("_deg") else length_unit
        if a == b:
            out[key] = 0.0
        elif not (math.isfinite(a) and math.isfinite(b)):
            out[key] = 1.0
        else:
            d = abs(a - b)
            out[key] = d / (d + u)
    return out


def execution_reward(success: bool, details: Mapping[str, float],
                     reference: Mapping[str, float], length_unit: float = 0.01,
                     angle_unit_deg: float = 10.0) -> float:
    """Success (1/0) minus the mean of :func:`distance_terms` (0 if there are none)."""
    terms = distance_terms(details, reference, length_unit, angle_unit_deg)
    return float(bool(success)) - (float(np.mean(list(terms.values()))) if terms else 0.0)


def reference_details(executor: Executor, scene: PreparedScene) -> dict[str, dict[str, float]]:
    """Skill → the details of the task's check on the teacher's runs in ``scene`` (the runs
    :meth:`Executor.prepare` made and checked)."""
    task = executor.task
    geometry = executor.teacher(scene.objects).geometry
    out = {}
    for i, skill in enumerate(task.skills):
        rollout = stitch([scene.reference[s] for s in task.skills[:i + 1]], geometry,
                         task.table_z)
        out[skill] = {k: float(v) for k, v in task.judge(skill, rollout).details.items()}
    return out


# --------------------------------------------------------------------------------------------
# One task
# --------------------------------------------------------------------------------------------


def _physics_steps(result) -> int:
    """PhysX steps of one execution (0 for the kinematic executor)."""
    return int(getattr(result, "physics_steps", 0) or 0)


@dataclass
class _Scene:
    scene: PreparedScene
    reference: dict[str, dict[str, float]]


def _outcome_row(o: SkillOutcome, reference: Mapping[str, float], cfg: RefinementConfig
                 ) -> dict[str, Any]:
    return {"skill": o.skill, "success": float(o.success), "reason": o.reason,
            "reward": execution_reward(o.success, o.details, reference, cfg.length_unit,
                                       cfg.angle_unit_deg),
            "started_from": o.started_from, "goal_error_cm": o.goal_error_cm,
            "details": o.details}


def refine_task(executor: Executor, plans: Mapping[str, SkillPlan],
                features: Mapping[str, np.ndarray], cfg: RefinementConfig, seed: int,
                progress: Callable[[str], None] | None = None
                ) -> tuple[dict[str, SkillPlan], list[dict], dict[str, dict]]:
    """Refine the task's skills in order (see the module docstring).

    ``plans``: skill → the learned skill's plan; ``features``: skill → the demos' raw
    features (M, n) for the step-size rule. Returns the refined plans, one row per search
    execution, and per skill the search's record (:meth:`RefineResult.as_dict`).
    """
    task = executor.task.name
    skills = executor.task.skills
    current = dict(plans)
    rows: list[dict] = []
    records: dict[str, dict] = {}
    for i, skill in enumerate(skills):
        start = current[skill].skill
        coords = search_coordinates(start, bias=True)
        if cfg.coordinates == "bias":
            coords = coords[coords[:, 0] < 0]
        scales = goal_step_scales(start, coords, features[skill], cfg.step)
        generation = [0]

        def reward(candidates: Sequence[Skill], i=i, skill=skill, generation=generation
                   ) -> list[float]:
            g = generation[0]
            generation[0] += 1
            per_scene = []
            for k in range(cfg.scenes_per_generation):
                scene = executor.prepare(search_seed(seed, task, i, g, k), g)
                sc = _Scene(scene, reference_details(executor, scene))
                values = []
                for c, cand in enumerate(candidates):
                    trial = {**current, skill: SkillPlan(cand, current[skill].duration,
                                                         current[skill].orientation)}
                    result = executor.execute(sc.scene, trial)
                    o = result.outcomes[i]
                    row = _outcome_row(o, sc.reference[skill], cfg)
                    rows.append({"task": task, "phase": "search", "generation": g,
                                 "candidate": c, "scene": k, "seed": sc.scene.seed,
                                 "seconds": result.seconds,
                                 "physics_steps": _physics_steps(result), **row})
                    values.append(row["reward"])
                per_scene.append(values)
            if progress:
                progress(f"{task}/{skill} generation {g}: mean reward "
                         f"{np.mean(per_scene):.3f}")
            return np.mean(per_scene, axis=0).tolist()

        res = refine(start, coords, reward, seed=cma_seed(seed, task, i), budget=cfg.budget,
                     population=cfg.population, scales=scales, batched=True)
        current[skill] = SkillPlan(res.skill, current[skill].duration,
                                   current[skill].orientation)
        records[skill] = {**res.as_dict(), "executions": res.evaluations
                          * cfg.scenes_per_generation}
        log.info("%s: %d coordinates (%s), %d executions", skill, len(coords),
                 ", ".join(coordinate_names(start, coords)[:4]), records[skill]["executions"])
    return current, rows, records


def evaluate(executor: Executor, plans: Mapping[str, Mapping[str, SkillPlan]],
             seeds: Sequence[int], cfg: RefinementConfig) -> list[dict]:
    """Execute every phase's plans (``{"before": plans, "after": plans}``) in the scenes of
    ``seeds`` (paired); one row per skill execution."""
    rows = []
    for i, s in enumerate(seeds):
        scene = executor.prepare(s, i)
        reference = reference_details(executor, scene)
        for phase, p in plans.items():
            result = executor.execute(scene, p)
            for k, o in enumerate(result.outcomes):  # the execution's steps on its first row
                rows.append({"task": executor.task.name, "phase": phase, "execution": i,
                             "seed": scene.seed, "objects": scene.describe()["objects"],
                             "seconds": result.seconds,
                             "physics_steps": _physics_steps(result) if k == 0 else 0,
                             **_outcome_row(o, reference[o.skill], cfg)})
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
    (``skills/<name>/<skill>/skill.pt``) and the refined ones (``skills/refined/...``).
    """
    if parts not in PARTS:
        raise ValueError(f"parts: expected one of {PARTS}, got {parts!r}")
    config = config or ExecutionConfig()
    refinement = refinement or RefinementConfig()
    out_dir = Path(out_dir)
    name, spec = prior
    spec = spec if isinstance(spec, PriorSpec) else prior_specs({name: spec})[name]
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
        if search & (demo_seeds | set(held_out)) or set(held_out) & demo_seeds:
            raise RuntimeError(f"{t}: a search, evaluation and demo seed coincide")
        after, search_rows, rec = refine_task(
            executor, before, {s: features[s] for s in d.skills}, refinement, seed,
            progress=say)
        rows += search_rows
        records.update(rec)
        for s in d.skills:
            path = Path("skills") / "refined" / s / "skill.pt"
            after[s].skill.save(out_dir / path)
            artefacts.append(str(path))
        rows += evaluate(executor, {"before": before, "after": after}, held_out, refinement)
        say(f"{t}: " + ", ".join(
            f"{s} {_rates([r for r in rows if r['phase'] == ph and r['task'] == t], [s])[s]:.2f}"
            f" ({ph})" for s in d.skills for ph in ("before", "after")))

    targets = [s for t in task_files for s in data[t].skills]
    phase = {ph: [r for r in rows if r["phase"] == ph] for ph in ("before", "after", "search")}
    executions = sum(rec["executions"] for rec in records.values())
    n_eval = len({(r["task"], r["execution"]) for r in phase["before"]})
    summary = {
        "before": _rates(phase["before"], targets),
        "after": _rates(phase["after"], targets),
        "reward_before": _mean_reward(phase["before"], targets),
        "reward_after": _mean_reward(phase["after"], targets),
        "executions": int(executions),
        "executions_per_skill": {s: int(records[s]["executions"]) for s in targets},
        "evaluation_executions": int(2 * n_eval),
        "physics_steps": int(sum(r.get("physics_steps", 0) for r in rows)),
        "seconds_per_execution": _median_seconds(rows),
        "prior": name,
        "population": refinement.population,
        "generations": refinement.generations,
        "coordinates": refinement.coordinates,
    }
    trials = [{k: v for k, v in r.items() if k != "details"} | {"prior": name,
                                                                "repetition": 0}
              for r in phase["before"] + phase["after"]]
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
                          "executions": records[s]["executions"], **trained.get(s, {}),
                          "search": records[s]} for s in targets},
        "search_trials": phase["search"],
        "evaluation_trials": phase["before"] + phase["after"],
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

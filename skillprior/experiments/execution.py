"""The execution experiment (paper Sec. V-D, "Learning Manipulation Skills").

The skills of each task are learned with each prior from all of the task's demonstrations
(:func:`skillprior.learn.training.train_from_skills`; the prior's pool is the other tasks)
and executed in NEW SAPIEN scenes by :class:`skillprior.sim.execute.executor.Executor` (its
docstring
says how scenes are drawn, skills followed and judged), ``executions`` times per task:

* **New seeds.** Execution ``i`` of a task draws its scene from :func:`execution_seed`: a
  ``SeedSequence`` whose spawn key differs from the demos' (checked against the file's demo
  seeds). All priors are executed in the same scenes (paired).
* **Prep failures.** A failed prep skill counts as failed; the skill after it starts from the
  teacher's prep state.
* **Controls** (:func:`control_plans`), executed in the same scenes: ``ground_truth`` — the
  task's noise-free rules as skills (they should succeed nearly always: a failure is the
  executor's or the check's); ``sabotaged`` — the same skills with the goal displaced by 5 cm
  along the task frame's x (:data:`skillprior.skill.plan.SABOTAGE_OFFSET`; they should fail:
  a check that passes them cannot tell a good skill from a bad one). With
  ``sabotage_directions`` also the direction sweep (:mod:`skillprior.experiments.sabotage`):
  the rules with the goal displaced 5 cm along each of the task frame's ±x, ±y, ±z
  (``sabotage_directions`` in the summary, ``sabotage_directions.md`` in the run directory).

Parts at execution (``execution_parts`` in the result). ``parts="oracle"``: the scene's parts
are the ground truth (the Kinect cloud labelled by the nearest mesh part, as in the demos).
``parts="extracted"``: the learned skills' features are boxes of parts extracted from the
demonstrations (:mod:`skillprior.perception`). Every object instance of a new scene was shown
in some demonstration of its task (the new combinations mix the slots of the task's object
sets), so its parts are those extracted there, transferred onto the new scene's cloud in the
object's own frame by nearest neighbour (:func:`part_library`, :func:`transferred_parts`,
:mod:`skillprior.perception.part_transfer`) — the paper's robot matching stored prototype parts
to the new object's model. An instance no demonstration showed raises. The controls always use
the ground truth (the rules are written in it). :func:`part_map_from_demos` (each extracted
part mapped to the ground-truth part it overlapped most) is the older approximation, kept for
callers that build an :class:`Executor` with a ``part_map``.

API
---
* :func:`run_execution` — train (per prior) and execute every skill of the task files; a
  JSON-ready dict (``summary``: per prior and control ``{"success": {"overall", <skill>:
  rate}, ...}``, ``physics_steps``, ``execution_parts``; ``per_skill``,
  ``trials`` one row per skill execution, ``artefacts``: skills, PNGs).
* :func:`run_from_config` — the same from a composed Hydra config (the registry's entry).

The Hydra app: ``python -m skillprior.apps.experiment experiment=execution`` (``conf/experiment/
execution.yaml``); the last stdout line is ``{<prior or control>: {"success": {"overall",
<skill>: rate}, "failures", "failures_by_skill", "reasons": {<skill>: {<label>: count}},
"wall_s_per_execution": {"median", "tasks": {<task>: median}, "n"}, ...}, "physics_steps": int,
"wall_s": {"total", "train", "workers", "prepare", "prepare_median", "execute", "png"},
"execution_parts": "oracle" | "extracted", "priors", "controls", "experiment", "run_dir",
"skipped"}`` (the meta prior's entry has ``paper_overall``, the paper's 77.8 %). A reason's
label names what failed (:func:`skillprior.sim.execute.executor.failure_label`: ``"check: <term>"``,
``"collision: arm-table"``, ...); a wall time per execution is the executor's time for one
scene's run of a task's skills by one prior or control (the scene's preparation — drawing,
the Kinect capture, the teacher's reference run — is ``wall_s.prepare``, once per scene for
all of them). After each task but the last, ``partial.json`` in the run directory holds the
summary so far (:data:`PARTIAL_FILE`).
"""

from __future__ import annotations

import itertools
import logging
import os
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from skillprior.data import TaskData, read_task
from skillprior.data.affordance import LabelledCloud
from skillprior.data.skill_data import SkillData
from skillprior.experiments.config_files import task_files as config_task_files
from skillprior.experiments.sabotage import TABLE_FILE, sweep_controls, sweep_summary, sweep_table
from skillprior.experiments.scene_pool import ordered_map, scene_workers
from skillprior.geometry import transform_points
from skillprior.learn.priors import PriorSpec, paper_specs
from skillprior.learn.task_skills import PARTS, task_skills
from skillprior.learn.training import PROGRAM_FILE, train_from_skills
from skillprior.names import AXES, name_key
from skillprior.perception.part_transfer import PartLibrary, PartPrototype, UnseenObjectError
from skillprior.reports.paper import PAPER
from skillprior.runs.folders import clean_json, write_json_atomic, write_text_atomic
from skillprior.sim.execute.controls import rule_skill
from skillprior.sim.execute.executor import ExecutionConfig, Executor, PreparedScene, SkillOutcome
from skillprior.sim.tasks import get_task
from skillprior.sim.tasks.registry import task_spec
from skillprior.sim.tasks.task import Task
from skillprior.sim.teach.demonstrator import DemonstratorConfig
from skillprior.skill import Skill, load_skill
from skillprior.skill.export import export_plan
from skillprior.skill.plan import SABOTAGE_OFFSET, SkillPlan, displace_goal, plans_from_demos

log = logging.getLogger(__name__)

NAME = "execution"
EXECUTION_KEY = 0x455845  # "EXE": the spawn key that separates execution seeds from demo seeds
PARTIAL_FILE = "partial.json"
"""Written into the run directory after each task but the last: the summary of the tasks done
(``{"status": "partial", "tasks_done", "wall_s", "summary"}``), for a run that stops early."""
CONTROLS = ("ground_truth", "sabotaged")
"""The controls executed beside the priors: the task's rules, and the rules with the goal
displaced (:func:`control_plans`)."""


def execution_seed(seed: int, task: str, index: int) -> int:
    """The layout seed of execution ``index`` of ``task`` (a non-negative int64).

    A ``SeedSequence`` of the run's seed with spawn key (EXECUTION_KEY, the task's name key
    (:func:`skillprior.names.name_key`), index): the demos'
    seeds (:func:`skillprior.sim.teach.generate.demo_seed`) use (task, object set, index), so the
    streams differ.
    """
    ss = np.random.SeedSequence(entropy=int(seed),
                                spawn_key=(EXECUTION_KEY, name_key(task), int(index)))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def part_map_from_demos(data: TaskData, whole: float = 0.9) -> dict[str, list[int | None]]:
    """For a task trained on extracted parts: slot → per extracted part (the whole object, always
    feature part 1, not listed), the ground-truth affordance part it overlapped most in the
    demos (:func:`skillprior.learn.task_skills.extracted_parts`; an index into ``("whole",
    *affordance parts)``), or None where the extracted part is (nearly) the whole object (it
    covers at least ``whole`` of the object's points on average) or matches nothing.

    This runs the part extraction over the task's demos once more (``task_skills`` does not
    return its part match).
    """
    from skillprior.learn.task_skills import extracted_parts

    per_demo, match = extracted_parts(data)
    keys = sorted(data.demos[0].objects, key=lambda k: int(k[1:]))
    out = {}
    for k, m in zip(keys, match, strict=True):
        m = m[1:]  # match[k][0] is the whole object's
        cover = [np.mean([np.mean(np.asarray(d[k].part_labels) == i) for d in per_demo])
                 for i in range(len(m))]
        out[k] = [None if c >= whole else g for c, g in zip(cover, m, strict=True)]
    return out


def read_task_files(task_files: Mapping[str, str | os.PathLike],
                    pool_files: Mapping[str, str | os.PathLike] | None = None
                    ) -> dict[str, TaskData]:
    """Read the tasks' files (and the pool's, for tasks not among them): each must exist, hold
    its task, and (the tasks proper) follow the rules the task's code has now."""
    files = {t: Path(p) for t, p in task_files.items()}
    files.update({t: Path(p) for t, p in (pool_files or {}).items() if t not in files})
    for t, p in files.items():
        if not p.is_file():
            raise FileNotFoundError(f"task file {p} not found (write it with "
                                    f"`python -m skillprior.apps.generate task={t}`)")
    data = {t: read_task(p) for t, p in files.items()}
    for t, d in data.items():
        if d.task != t:
            raise ValueError(f"{files[t]}: holds task {d.task!r}, expected {t!r}")
    for t in task_files:
        check_rules(data[t], get_task(t), files[t])
    return data


def check_rules(data: TaskData, task: Task, path: str | os.PathLike = "the task file") -> None:
    """Raise ValueError if the file's demos followed other rules than the task's code has now
    (``attrs["rules"]``, written by the generator; files without it pass): the skills would be
    learned from one task and judged against another. Regenerate the file."""
    recorded = (data.attrs or {}).get("rules")
    if recorded is None:
        return
    now = clean_json({s: task.rules[s].describe() for s in task.skills})
    differ = sorted(s for s in set(now) | set(recorded)
                    if clean_json(recorded.get(s)) != now.get(s))
    if differ:
        formulas = {s: {a: (recorded.get(s, {}).get(a, {}).get("formula"),
                            now.get(s, {}).get(a, {}).get("formula")) for a in AXES}
                    for s in differ}
        raise ValueError(f"{path}: its demos followed other rules for {differ} than "
                         f"skillprior.sim.tasks.{task.name} has now (file, code): {formulas}; "
                         "regenerate it (python -m skillprior.apps.generate "
                         f"task={task.name})")


def part_library(data: TaskData, task: Task) -> PartLibrary:
    """The extracted parts of every object instance the task's demos showed, as prototypes to
    transfer onto new scenes: key (slot, object set k) → the union of the object-frame clouds
    and matched part labels (:func:`skillprior.learn.task_skills.extracted_parts`, the same
    extraction and cache as training) of the demos of object set k (which showed
    ``task.object_sets[k]``'s object in that slot; its catalogue name is checked).

    A truth-free perception's model, whose frame is its segment's (each demo's
    ``kinect.settings["model_frames"][slot]``, ``T_object_model``, recorded for scoring), is
    mapped into the object's frame first, the frame the new scenes' clouds are in; without
    that, the demos' clouds of one instance would be stacked turned and shifted against each
    other and against the new cloud."""
    from skillprior.learn.task_skills import extracted_parts

    per_demo, _ = extracted_parts(data)
    clouds: dict[tuple[str, int], list] = {}
    n_parts: dict[tuple[str, int], int] = {}
    for d, objs in zip(data.demos, per_demo, strict=True):
        kinect = getattr(d, "kinect", None)
        frames = {}  # a truth-assisted model's frame is the object's (identity up to rounding)
        if kinect is not None and not kinect.settings.get("use_truth", True):
            frames = kinect.settings.get("model_frames") or {}
        k = int(d.object_set)
        if not 0 <= k < len(task.object_sets):
            raise ValueError(f"{task.name}: demo seed {d.seed} has object set {k}; the task "
                             f"has {len(task.object_sets)}")
        for slot in task.slots:
            want = getattr(task.object_sets[k], slot).name
            if d.objects[slot].name != want:
                raise ValueError(f"{task.name}: demo seed {d.seed} (object set {k}) shows "
                                 f"{d.objects[slot].name!r} in {slot}; the task's set has "
                                 f"{want!r}: regenerate the file")
            points = objs[slot].points
            if slot in frames:
                points = transform_points(np.asarray(frames[slot], np.float64).reshape(4, 4),
                                          points)
            clouds.setdefault((slot, k), []).append((points, objs[slot].part_labels))
            n_parts[(slot, k)] = int(objs[slot].n_parts)
    return PartLibrary({key: PartPrototype.union(c, n_parts[key]) for key, c in clouds.items()})


def instance_sets(task: Task, scene: PreparedScene) -> tuple[int, ...]:
    """The object set of each slot's object in ``scene`` (its drawn sets, else found)."""
    if scene.object_sets:
        return tuple(scene.object_sets)
    out = []
    for slot in task.slots:
        choice = getattr(scene.objects, slot)
        found = [k for k, objects in enumerate(task.object_sets)
                 if getattr(objects, slot) == choice]
        if not found:
            raise UnseenObjectError(f"{task.name}/{slot}: {choice.name!r} is in none of the "
                                    "task's object sets, so no demonstration showed it")
        out.append(found[0])
    return tuple(out)


def transferred_parts(library: PartLibrary, task: Task, scene: PreparedScene
                      ) -> dict[str, LabelledCloud]:
    """slot → the scene's cloud (object frame) labelled with the extracted parts of the demos
    that showed the same instance (:meth:`PartLibrary.transfer`: nearest prototype point); the
    parts are named ``extracted_<i>``. An instance no demo showed raises
    :class:`UnseenObjectError`; a part no point of the new cloud falls in, ValueError."""
    out = {}
    for slot, k in zip(task.slots, instance_sets(task, scene), strict=True):
        cloud = scene.parts[slot]
        labels = library.transfer((slot, k), cloud.points)
        n = library.n_parts((slot, k))
        empty = [i for i in range(n) if not np.any(labels == i)]
        if empty:
            raise ValueError(f"{task.name}/{slot} (object set {k}): extracted parts {empty} got "
                             f"no point of the new cloud ({len(labels)} points)")
        out[slot] = LabelledCloud(cloud.points, labels,
                                tuple(f"extracted_{i + 1}" for i in range(n)))
    return out


def control_plans(data: TaskData, task: Task, controls: Sequence[str],
                  offset: Sequence[float] = SABOTAGE_OFFSET) -> dict[str, dict[str, SkillPlan]]:
    """The controls' plans (the demos' durations and orientation paths): ``ground_truth`` —
    the task's noise-free rules (:func:`rule_skill`); ``sabotaged`` — the same with the goal
    displaced by ``offset`` m in the task frame (:func:`displace_goal`)."""
    unknown = [c for c in controls if c not in CONTROLS]
    if unknown:
        raise ValueError(f"controls: unknown {unknown}; known: {CONTROLS}")
    rule = plans_from_demos(data, {s: rule_skill(task, s) for s in data.skills})
    made = {"ground_truth": rule,
            "sabotaged": {s: displace_goal(p, offset) for s, p in rule.items()}}
    return {c: made[c] for c in controls}


def _rate(rows: Sequence[Mapping]) -> float | None:
    return float(np.mean([r["success"] for r in rows])) if rows else None


def _median(values: Sequence[float]) -> float | None:
    return float(np.median(values)) if len(values) else None


def wall_times(seconds: Sequence[tuple[str, float]]) -> dict[str, Any]:
    """``{"median", "tasks": {<task>: median}, "n"}`` of (task, wall s) pairs: one per
    execution of a task's skills in one scene (the executor's part: features, roll-out, IK,
    PhysX, judging; not the scene's preparation)."""
    tasks = list(dict.fromkeys(t for t, _ in seconds))
    return {"median": _median([s for _, s in seconds]),
            "tasks": {t: _median([s for u, s in seconds if u == t]) for t in tasks},
            "n": len(seconds)}


def summarise(trials: Sequence[Mapping], skills: Sequence[str],
              seconds: Sequence[tuple[str, float]] | None = None) -> dict[str, Any]:
    """``{"success": {"overall", <skill>...}, "tasks": {...}, "n_executions", "failures",
    "failures_by_skill": {<skill>: {reason: count}}, "reasons": {<skill>: {label: count}}}``
    over ``trials`` (one prior's rows); ``reasons`` counts each failed execution's
    ``failure`` label (:func:`skillprior.sim.execute.executor.failure_label`: the reason with what
    failed, e.g. ``"collision: arm-table"``, ``"check: edge_above_table"``). With ``seconds``
    (task, wall s per execution) also ``"wall_s_per_execution"`` (:func:`wall_times`)."""
    success = {"overall": _rate(trials)}
    success.update({s: _rate([t for t in trials if t["skill"] == s]) for s in skills})
    tasks = list(dict.fromkeys(t["task"] for t in trials))
    out = {
        "success": success,
        "tasks": {t: _rate([r for r in trials if r["task"] == t]) for t in tasks},
        "n_executions": len(trials),
        "failures": dict(sorted(Counter(t["reason"] for t in trials
                                        if not t["success"]).items())),
        "failures_by_skill": {s: dict(sorted(Counter(t["reason"] for t in trials
                                                     if t["skill"] == s and not t["success"]
                                                     ).items())) for s in skills},
        "reasons": {s: dict(sorted(Counter(t.get("failure") or t["reason"] for t in trials
                                           if t["skill"] == s and not t["success"]
                                           ).items())) for s in skills},
    }
    if seconds is not None:
        out["wall_s_per_execution"] = wall_times(seconds)
    return out


def _per_prior(trials: Sequence[Mapping], scenes: Sequence[Mapping], names: Sequence[str],
               skills: Sequence[str]) -> dict[str, dict]:
    """:func:`summarise` of each prior's / control's rows, with its wall times per execution."""
    return {n: summarise([r for r in trials if r["prior"] == n], skills,
                         [(sc["task"], sc["seconds"][n]) for sc in scenes]) for n in names}


def _png_title(task: str, index: int, outcome: SkillOutcome, prior: str, objects) -> str:
    verdict = "success" if outcome.success else f"FAILED ({outcome.failure})"
    start = "" if outcome.started_from != "teacher" else ", from the teacher's prep state"
    names = ", ".join(f"{s} {n}" for s, n in objects.items())
    return f"{task} #{index}, {outcome.skill} ({prior}{start}): {verdict}; {names}"


class SceneRunner:
    """One scene of the execution experiment, as a job (``(task, index, seed)``) for
    :func:`skillprior.experiments.scene_pool.ordered_map`: the scene drawn from the seed
    (:meth:`Executor.prepare`), every plan of the task executed in it (the priors', the
    controls'), the priors' PNGs written under ``out_dir``; returns {"scene", "trials",
    "pngs", "physics_steps", "rejections", "log"}. ``payload``: task → (name → skill → plan,
    the task's part library or None). One :class:`Executor` per task and process."""

    def __init__(self, config: ExecutionConfig, demonstrator: DemonstratorConfig | None,
                 payload: Mapping[str, tuple[Mapping[str, Mapping[str, SkillPlan]],
                                             PartLibrary | None]],
                 priors: Sequence[str], many: bool, out_dir: str | os.PathLike) -> None:
        self.config = config
        self.demonstrator = demonstrator
        self.payload = dict(payload)
        self.priors = list(priors)
        self.many = bool(many)
        self.out_dir = Path(out_dir)
        # how a worker process finds each task: a plug-in resolved here by its name alone
        # (from a task file or a config) is only known to this process's registry
        self.task_specs = {t: task_spec(t) for t in self.payload}
        self._executors: dict[str, Executor] = {}

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_executors": {}}  # each process builds its own scenes

    def executor(self, task: str) -> Executor:
        if task not in self._executors:
            self._executors[task] = Executor(get_task(self.task_specs[task]), self.config,
                                             self.demonstrator)
        return self._executors[task]

    def __call__(self, job: tuple[str, int, int]) -> dict[str, Any]:
        t, i, s = job
        config, out_dir = self.config, self.out_dir
        plans, library = self.payload[t]
        executor = self.executor(t)
        task = executor.task
        prep_tic = time.perf_counter()
        scene = executor.prepare(s, i)
        if library is not None:
            scene = replace(scene, skill_parts=transferred_parts(library, task, scene))
        record = {"task": t, "execution": i, **scene.describe(), "seconds": {},
                  "prepare_s": time.perf_counter() - prep_tic, "png_s": 0.0}
        trials, pngs, lines, steps = [], [], [], 0
        for name in plans:
            result = executor.execute(scene, plans[name])
            steps += int(result.physics_steps)
            record["seconds"][name] = result.seconds
            png_tic = time.perf_counter()
            suffix = f"_{name}" if self.many else ""
            for k, (o, run) in enumerate(zip(result.outcomes, result.runs, strict=True)):
                png = None
                if (config.png and name in self.priors  # pictures of the priors' executions
                        and (config.png_executions is None or i < config.png_executions)):
                    last = k == len(result.outcomes) - 1
                    rel = Path("png") / (f"{t}_e{i}{suffix}.png" if last
                                         else f"{t}_e{i}_{o.skill}{suffix}.png")
                    title = _png_title(t, i, o, name, scene.describe()["objects"])
                    # the strip: first, contact and last frame (physics); else the end state
                    if executor.save_strip(result, k, out_dir / rel, title) is None:
                        executor.save_png(scene, run.end, out_dir / rel, title)
                    png = str(rel)
                    pngs.append(png)
                trials.append({"prior": name, "control": name not in self.priors, "task": t,
                               "skill": o.skill, "execution": i,
                               "repetition": i, "success": float(o.success),
                               "reason": o.reason, "failure": o.failure,
                               "started_from": o.started_from,
                               "goal_error_cm": o.goal_error_cm,
                               "goal_distance_cm": (None if o.goal_error_cm is None else
                                                    float(np.linalg.norm(o.goal_error_cm))),
                               "steps": o.steps,
                               "objects": scene.describe()["objects"],
                               "object_sets": list(scene.object_sets), "seed": scene.seed,
                               "details": o.details, "detail": o.detail,
                               "physics_steps": o.physics_steps, "png": png})
            record["png_s"] += time.perf_counter() - png_tic
            lines.append(f"{t} #{i} ({name}): " + ", ".join(
                f"{o.skill} {'ok' if o.success else o.reason}" for o in result.outcomes))
        return {"scene": record, "trials": trials, "pngs": pngs, "physics_steps": steps,
                "rejections": dict(scene.rejections), "log": lines}


def run_execution(task_files: Mapping[str, str | os.PathLike],
                  pool_files: Mapping[str, str | os.PathLike] | None,
                  priors: Mapping[str, PriorSpec | Mapping | str], out_dir: str | os.PathLike, *,
                  parts: str = "oracle", n_demos: int | None = None, seed: int = 0,
                  ssvs: Mapping | None = None, min_std: float = 0.0, rtol: float | None = None,
                  config: ExecutionConfig | None = None,
                  demonstrator: DemonstratorConfig | None = None,
                  skill_dir: str | os.PathLike | None = None,
                  controls: Sequence[str] = CONTROLS,
                  sabotage_offset: Sequence[float] = SABOTAGE_OFFSET,
                  sabotage_directions: bool = False,
                  progress: bool = False, workers: int | None = None) -> dict[str, Any]:
    """Learn the skills of ``task_files`` with each prior (the pool: ``pool_files``' other
    tasks), execute each ``config.executions`` times in new scenes, return the results.

    ``skill_dir``: execute the skills saved there (``<skill_dir>/<skill>/skill.pt``, e.g. a
    ``skillprior.apps.train`` run) instead of training (then ``priors`` only names them). All priors
    and ``controls`` (:func:`control_plans`: ``ground_truth``, the rules; ``sabotaged``, the
    rules with the goal displaced by ``sabotage_offset``) are executed in the same scenes
    (paired). ``parts="extracted"``: the learned skills see the scene's parts transferred from
    the demos (:func:`transferred_parts`); the controls always see the ground truth (the rules
    are written in it). ``sabotage_directions``: also the rules with the goal displaced 5 cm
    along each of the task frame's ±x, ±y, ±z in the same scenes
    (:mod:`skillprior.experiments.sabotage`; the direction equal to ``sabotage_offset`` is the
    ``sabotaged`` control's trials): the summary gets ``sabotage_directions`` (per direction
    and skill the failure rate and reasons) and ``out_dir`` the markdown table
    ``sabotage_directions.md``; without it the result is as before.

    ``workers``: the scenes (one per task and execution, independent) run in that many spawned
    processes, one thread each (:mod:`skillprior.experiments.scene_pool`; None: the job's cores,
    :func:`~skillprior.experiments.scene_pool.scene_workers`); the results are those of
    ``workers=1`` (one process), in the same order.

    Writes the skills (``skills/<prior>/<skill>/skill.pt``, and ``skill.pt2`` with the plan
    executed: :func:`skillprior.skill.export.export_plan`) and, with ``config.png``, a PNG per
    skill of the priors' executions (the head camera's first, contact and last frame; a
    kinematic run: its end state): ``png/<task>_e<i>[_<prior>].png`` for the main skill of
    execution i, ``png/<task>_e<i>_<prep>[_<prior>].png`` for its prep skill (the prior's name
    where there are several priors or controls), under ``out_dir``.
    """
    from tqdm import tqdm

    if parts not in PARTS:
        raise ValueError(f"parts: expected one of {PARTS}, got {parts!r}")
    config = config or ExecutionConfig()
    out_dir = Path(out_dir)
    specs = paper_specs(priors)  # a bare "meta": the paper's
    if not specs:
        raise ValueError("no prior to learn the skills with (priors is empty)")
    controls = list(controls)
    clash = sorted(set(specs) & set(controls))
    if clash:
        raise ValueError(f"priors {clash} share their names with controls; rename them or leave "
                         "the controls out (experiment.controls)")
    sweep, executed_as = (sweep_controls(controls, sabotage_offset) if sabotage_directions
                          else ({}, {}))
    clash = sorted(set(specs) & set(sweep))
    if clash:
        raise ValueError(f"priors {clash} share their names with the sabotage sweep's controls")
    sampled = any(s.sampled for s in specs.values()) and skill_dir is None
    tic = time.perf_counter()
    data = read_task_files(task_files, pool_files if sampled else None)
    skills: dict[str, SkillData] = {}
    for d in data.values():
        skills.update(task_skills(d, parts))
    targets = [s for t in task_files for s in data[t].skills]
    artefacts: list[str] = []
    trained: dict[str, dict] = {}
    learned: dict[str, dict[str, Skill]] = {}
    for name, spec in specs.items():
        if skill_dir is not None:
            learned[name] = {s: load_skill(Path(skill_dir) / s / "skill.pt") for s in targets}
            continue
        where = out_dir / "skills" / name
        res = train_from_skills(skills, targets, spec, where, n_demos=n_demos, seed=seed,
                                ssvs=ssvs, prior_name=name, min_std=min_std, rtol=rtol,
                                progress=progress)
        trained[name] = {s: {k: row[k] for k in ("precision", "recall", "accuracy",
                                                 "train_rmse_cm", "selected")}
                         for s, row in res["per_skill"].items()}
        learned[name] = {s: load_skill(where / p) for s, p in res["skills"].items()}
        artefacts += [str((where / p).relative_to(out_dir)) for p in res["skills"].values()]
    train_s = time.perf_counter() - tic

    trials: list[dict[str, Any]] = []
    scenes: list[dict[str, Any]] = []
    rejected: Counter[str] = Counter()
    many = len(specs) + len(controls) > 1
    physics_steps = 0
    payload: dict[str, tuple[dict[str, dict[str, SkillPlan]], PartLibrary | None]] = {}
    jobs: list[tuple[str, int, int]] = []
    for t in task_files:
        d = data[t]
        task = get_task(t)
        plans = {n: plans_from_demos(d, {s: learned[n][s] for s in d.skills}) for n in specs}
        if skill_dir is None:  # each trained skill also as the program of the plan executed
            for n, s in itertools.product(specs, d.skills):
                program = Path("skills") / n / s / PROGRAM_FILE
                export_plan(plans[n][s], out_dir / program, settle=config.settle,
                            rate_hz=config.rate_hz,
                            part_names=task.task_part_names if parts == "oracle" else None)
                artefacts.append(str(program))
        plans.update(control_plans(d, task, controls, sabotage_offset))
        if sweep:  # the direction sweep: the rules, displaced along each axis direction
            rule = control_plans(d, task, ["ground_truth"])["ground_truth"]
            plans.update({n: {s: displace_goal(p, off) for s, p in rule.items()}
                          for n, off in sweep.items()})
        payload[t] = (plans, part_library(d, task) if parts == "extracted" else None)
        demo_seeds = {int(x.seed) for x in d.demos}
        for i in range(config.executions):
            s = execution_seed(seed, t, i)
            if s in demo_seeds:  # never in practice (other spawn keys); checked all the same
                raise RuntimeError(f"{t}: execution seed {s} is a demo's seed")
            jobs.append((t, i, s))
    runner = SceneRunner(config, demonstrator, payload, list(specs), many, out_dir)
    n_workers = scene_workers(workers, len(jobs))
    bar = tqdm(total=len(jobs), desc=f"execution ({n_workers} process"
               f"{'es' if n_workers > 1 else ''})", unit="scene", disable=not progress)
    for (t, i, _), done_scene in zip(jobs, ordered_map(runner, jobs, n_workers), strict=True):
        rejected.update(done_scene["rejections"])
        scenes.append(done_scene["scene"])
        trials += done_scene["trials"]
        artefacts += done_scene["pngs"]
        physics_steps += done_scene["physics_steps"]
        for line in done_scene["log"]:
            log.info("%s", line)
        bar.update()
        done = list(task_files)[:list(task_files).index(t) + 1]
        if i == config.executions - 1 and len(done) < len(task_files):
            # a run that stops keeps what it finished
            write_json_atomic(out_dir / PARTIAL_FILE, {
                "status": "partial", "tasks_done": done, "wall_s": time.perf_counter() - tic,
                "summary": {**_per_prior(trials, scenes, [*specs, *controls],
                                         [s for u in done for s in data[u].skills]),
                            "priors": list(specs), "controls": controls,
                            **({"sabotage_directions": sweep_summary(
                                trials, [s for u in done for s in data[u].skills], executed_as)}
                               if executed_as else {})}})
    bar.close()
    names = [*specs, *controls]
    per_prior = _per_prior(trials, scenes, names, targets)
    for n, spec in specs.items():  # the paper's figure beside the meta prior's
        if spec.kind == "meta":
            per_prior[n]["paper_overall"] = PAPER.get("execution_success")
    total = time.perf_counter() - tic
    wall = {"total": total, "train": train_s, "workers": n_workers,
            "prepare": float(sum(sc["prepare_s"] for sc in scenes)),
            "prepare_median": _median([sc["prepare_s"] for sc in scenes]),
            "execute": float(sum(v for sc in scenes for v in sc["seconds"].values())),
            "png": float(sum(sc["png_s"] for sc in scenes))}
    summary = {**per_prior, "physics_steps": physics_steps, "execution_parts": parts,
               "wall_s": wall,
               "priors": list(specs), "controls": controls,
               "sabotage_offset_m": [float(v) for v in sabotage_offset]}
    if executed_as:
        summary["sabotage_directions"] = sweep_summary(trials, targets, executed_as)
        table = sweep_table(summary["sabotage_directions"], targets,
                            [r for r in trials if r["prior"] == "ground_truth"]
                            if "ground_truth" in controls else None)
        write_text_atomic(out_dir / TABLE_FILE, table)
        artefacts.append(TABLE_FILE)
    return {
        "experiment": NAME,
        "settings": {"tasks": list(task_files), "priors": {n: vars(s) for n, s in specs.items()},
                     "parts": parts, "execution_parts": parts, "controls": controls,
                     "sabotage_offset_m": [float(v) for v in sabotage_offset],
                     "sabotage_directions": bool(sabotage_directions),
                     "n_demos": n_demos, "seed": seed,
                     "execution": asdict(config), "skill_dir": None if skill_dir is None
                     else str(skill_dir), "train_seconds": train_s,
                     "execution_seconds": total - train_s, "workers": n_workers},
        "summary": summary,
        "per_skill": {n: {s: {"success": per_prior[n]["success"][s],
                              **trained.get(n, {}).get(s, {})} for s in targets}
                      for n in names},
        "physics_steps": physics_steps,
        "scenes": scenes,
        "rejected_scenes": dict(sorted(rejected.items())),
        "trials": trials,
        "artefacts": artefacts,
    }


def _flag(exp: Mapping, key: str) -> bool:
    """``exp[key]`` as a bool (absent or null: False); anything but a bool raises."""
    value = exp.get(key)
    if value is None:
        return False
    if not isinstance(value, bool):
        raise ValueError(f"experiment.{key}: expected true or false, got {value!r}")
    return value


def run_from_config(config: Mapping, run_dir: str | os.PathLike) -> dict[str, Any]:
    """:func:`run_execution` from a composed ``conf/experiment.yaml`` with
    ``experiment=execution`` (plain containers, as ``app.job_config`` gives)."""
    exp = dict(config["experiment"])
    sweep = _flag(exp, "sabotage_directions")
    pool_dir = Path(exp.get("pool_dir") or config["data_dir"])
    pool = {t: str(pool_dir / f"{t}.h5") for t in exp.get("pool_tasks") or []}
    priors = dict(config.get("priors") or {})
    if exp.get("priors") is not None:  # a subset of the composed priors, in this order
        priors = {n: priors[n] for n in exp["priors"]}
    demo = exp.get("demonstrator")
    return run_execution(
        config_task_files(config), pool, priors, run_dir, parts=config.get("parts", "oracle"),
        n_demos=exp.get("n_demos"), seed=int(config["seed"]), ssvs=config.get("ssvs"),
        min_std=float(exp.get("min_feature_std") or 0.0),
        rtol=None if exp.get("pinv_rtol") is None else float(exp["pinv_rtol"]),
        config=ExecutionConfig.from_mapping(exp),
        demonstrator=DemonstratorConfig(**dict(demo)) if demo else None,
        skill_dir=exp.get("skill_dir"),
        controls=CONTROLS if exp.get("controls") is None else list(exp["controls"]),
        sabotage_offset=(SABOTAGE_OFFSET if exp.get("sabotage_offset") is None
                         else [float(v) for v in exp["sabotage_offset"]]),
        sabotage_directions=sweep,
        progress=bool(config.get("progress", False)),
        workers=None if exp.get("workers") is None else int(exp["workers"]))

"""Executing skills of one task in new SAPIEN scenes (paper Sec. V-D, "Learning Manipulation
Skills"): scenes, following by IK, stitching, judging.

* **New scenes.** :meth:`Executor.prepare` draws the objects slot by slot across the task's
  object sets (:func:`draw_objects`: ``o1`` from one set, ``o2`` from another, ...; by default
  never one of the demonstrated combinations) and a layout with :meth:`Task.sample_layout` from
  the seed it is given. The head Kinect models the objects as in the demos
  (:meth:`Demonstrator.capture`: four views, fused; ``clouds="mesh"`` samples the meshes
  instead, faster).
* **A solvable scene.** Before any learned skill runs, the task's own teacher (its noise-free
  rule, its way points, no wobble) performs every skill in the scene; a scene where the teacher
  misses the IK, collides or fails a check is drawn again (as the demonstrator does), so every
  failure counted is the learned skill's. The teacher's runs are also the fallback states.
* **Each skill in order.** At the skill's start the object features are computed from the
  clouds at the objects' current poses, in the task frame at the hand's current position
  (:func:`skillprior.skill.plan.scene_features`: the same code and order as the training
  features). The skill's DMP is rolled out for x, y, z from the hand's position (for
  ``settle`` = 2 × the demos' mean duration, until it has come to rest); the orientation follows
  the plan's orientation path over normalised time, or the task's own schedule
  (``orientation="task"``). The PR2's arm follows by IK (:func:`skillprior.robot.track_ik`, from
  the current joints, no restarts); the grasped object moves with the hand and pushed objects
  move as the task's :meth:`Task.replay_objects` says (in PhysX they are simulated).
* **Judging.** A skill is judged by :meth:`Task.judge` on the execution's rollout (the task's
  success check after its last skill, its :meth:`Task.prep_check` after a prep skill). Any IK
  failure (a target out of reach, or a joint jump > ``max_joint_step``) fails the skill
  (reported, never raised), and so does a collision between objects that may not touch
  (:func:`skillprior.sim.execute.collisions.collisions`) or an object pushed more than ``table_tol``
  (1 cm) into the table (``collisions="report"`` only records them).
* **Prep failures.** If a prep skill fails, it is counted failed and the following skill starts
  from the teacher-made prep state (the paper: "another execution was performed to evaluate the
  following manipulation skill").

>>> ex = Executor("place", ExecutionConfig(clouds="mesh"))
>>> scene = ex.prepare(seed=123)
>>> result = ex.execute(scene, {"place": SkillPlan(rule_skill(ex.task, "place"), 2.6)})
>>> [o.success for o in result.outcomes]
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from skillprior.data.affordance import LabelledCloud
from skillprior.dmp import rollout as dmp_rollout
from skillprior.geometry import quat_wxyz
from skillprior.names import COMPONENTS
from skillprior.robot import solve_ik, track_ik
from skillprior.robot.kinematics import ArmKinematics
from skillprior.sim.execute.collisions import collisions
from skillprior.sim.execute.physx_arm import PhysicsConfig
from skillprior.sim.execute.physx_world import (
    PhysicalRun,
    PhysicalWorld,
    contact_failures,
    save_strip,
)
from skillprior.sim.tasks import get_task
from skillprior.sim.tasks.features import PartFeatures
from skillprior.sim.tasks.object_geometry import Geometry
from skillprior.sim.tasks.object_sets import ObjectSet
from skillprior.sim.tasks.outcomes import Success
from skillprior.sim.tasks.rollouts import LayoutRejected, Rollout, SkillContext
from skillprior.sim.tasks.task import Task
from skillprior.sim.teach.demonstrator import (
    DemoError,
    Demonstrator,
    DemonstratorConfig,
    arm_kinematics,
    plan_path,
)
from skillprior.sim.world.scene import DEFAULT_JOINTS
from skillprior.skill.export import RATE_HZ, SETTLE, rollout_grid
from skillprior.skill.plan import OrientationPath, SkillPlan, scene_features

log = logging.getLogger(__name__)

CLOUDS = ("kinect", "mesh")
ORIENTATIONS = ("demos", "task")
COLLISIONS = ("fail", "report")
REASONS = ("ok", "check", "ik", "joint_jump", "collision", "knocked_off")
"""Why a skill execution ended as it did: success, failed check, IK miss, joint jump, collision,
an object knocked off the table (PhysX only)."""


@dataclass(frozen=True)
class ExecutionConfig:
    """How skills are executed and judged (lengths in m, angles in rad, times in s).

    executions: per skill (paper: 3). new_combinations: draw only object combinations that no
    demo showed. clouds: ``kinect`` (the demos' capture) or ``mesh`` (mesh samples).
    orientation: ``demos`` (mean orientation path) or ``task`` (the teacher's schedule).
    settle: the DMP runs for ``settle`` × the demos' mean duration τ, until it has come to rest
    (a DMP runs until its phase decays: at 2τ, x = e^-8, while at τ the late Gaussians still
    push ~e^-4 of their weight, mm to cm in a new scene: at 1.3τ a wipe prep was still 4 mm
    below where it came to rest).
    position_tol / orientation_tol: IK (a target missed by more fails the skill).
    max_joint_step: rad between consecutive samples (more: a joint jump, failed).
    collisions: ``fail`` — objects that may not touch overlapping (boxes, beyond
    ``overlap_tol``), or an object more than ``table_tol`` below the table top, fail the skill
    (a real table or object would stop the arm or be knocked over); ``report`` — only recorded.
    max_attempts: scenes drawn before giving up on an execution. mesh_points: samples per
    object for ``clouds="mesh"``. png: write the end state of every skill execution.
    png_executions: only the first k executions of each task get pictures (None: all; the
    results are the same, the pictures are the run's slowest artefacts: ≈ 0.1 s a frame).
    physics: execute in PhysX (:mod:`skillprior.sim.execute.physx_world`: the arm tracks the IK
    joint path
    through PD drives, objects are rigid bodies, every skill is judged on the simulated states
    and contacts); False: the kinematic replay (objects moved by the task's script).
    physics_hz / control_hz: PhysX and control rates (:class:`~skillprior.sim.execute.physx_arm.
    PhysicsConfig`). settle_s: the longest settle after a task's last skill.
    """

    executions: int = 3
    new_combinations: bool = True
    clouds: str = "kinect"
    orientation: str = "demos"
    settle: float = SETTLE
    rate_hz: float = RATE_HZ
    position_tol: float = 1e-3
    orientation_tol: float = 1e-2
    max_joint_step: float = 0.15
    collisions: str = "fail"
    overlap_tol: float = 0.003
    table_tol: float = 0.01
    max_attempts: int = 30
    mesh_points: int = 4000
    png: bool = True
    png_executions: int | None = None
    physics: bool = True
    physics_hz: float = 500.0
    control_hz: float = 100.0
    settle_s: float = 5.0

    def __post_init__(self) -> None:
        for name, value, allowed in (("clouds", self.clouds, CLOUDS),
                                     ("orientation", self.orientation, ORIENTATIONS),
                                     ("collisions", self.collisions, COLLISIONS)):
            if value not in allowed:
                raise ValueError(f"execution {name}: expected one of {allowed}, got {value!r}")
        if self.png_executions is not None and self.png_executions < 0:
            raise ValueError(f"png_executions must be None or >= 0, got {self.png_executions}")
        if self.executions < 1:
            raise ValueError(f"executions must be >= 1, got {self.executions}")
        if not self.settle >= 1.0:
            raise ValueError(f"settle must be >= 1 (a multiple of the duration), got "
                             f"{self.settle}")

    @classmethod
    def from_mapping(cls, cfg: Mapping | None) -> ExecutionConfig:
        known = set(cls.__dataclass_fields__)
        given = {k: v for k, v in dict(cfg or {}).items() if k in known and v is not None}
        return cls(**given)


def draw_objects(task: Task, rng: np.random.Generator, new_only: bool = True
                 ) -> tuple[ObjectSet, tuple[int, ...]]:
    """Objects slot by slot from the task's object sets: (ObjectSet, the set of each slot).

    ``new_only``: never a combination a demo showed (every slot from one set).
    """
    n = len(task.object_sets)
    slots = task.slots
    combos = [c for c in itertools.product(range(n), repeat=len(slots))
              if not (new_only and len(set(c)) == 1)]
    pick = combos[int(rng.integers(len(combos)))]
    objects = ObjectSet(**{slot: getattr(task.object_sets[k], slot)
                           for k, slot in zip(pick, slots, strict=True)})
    return objects, tuple(int(k) for k in pick)


class _SceneTeacher(Demonstrator):
    """The demonstrator's scene and Kinect capture for any object combination (its
    ``object_set`` is replaced by ``objects``; nothing else changes)."""

    def __init__(self, task: Task, objects: ObjectSet, config: DemonstratorConfig) -> None:
        super().__init__(task, 0, config)
        self.choices = dict(objects.items())
        self.models = {slot: c.build() for slot, c in self.choices.items()}
        self.geometry = {slot: Geometry(m) for slot, m in self.models.items()}


@dataclass
class ArmState:
    """Joints (8,), the hand's pose (4, 4) and every object's pose (slot → (4, 4))."""

    q: np.ndarray
    hand: np.ndarray
    poses: dict[str, np.ndarray]


@dataclass
class SkillRun:
    """The arm and objects over one skill (first sample = the state it started from)."""

    skill: str
    q: np.ndarray  # (N, 8)
    hand: np.ndarray  # (N, 4, 4)
    poses: dict[str, np.ndarray]  # slot → (N, 4, 4)
    problem: str = "ok"  # ok | ik | joint_jump
    problem_detail: str = ""
    planned_steps: int = 0
    goal_offset: np.ndarray | None = None  # (3,) the skill's goal − start (learned: skill(φ))
    rule_offset: np.ndarray | None = None  # (3,) the task rule's noise-free goal − start
    physical: PhysicalRun | None = None  # the PhysX run (its rows are q, hand, poses above)

    @property
    def end(self) -> ArmState:
        return ArmState(self.q[-1], self.hand[-1], {s: T[-1] for s, T in self.poses.items()})


def stitch(runs: Sequence[SkillRun], geometry: Mapping[str, Geometry], table_z: float
           ) -> Rollout:
    """Consecutive runs as one :class:`Rollout` (shared boundary samples once), with segments;
    runs played in PhysX add which object pairs touch at each sample and the particles' end."""
    hand = [runs[0].hand[:1]]
    poses = {s: [T[:1]] for s, T in runs[0].poses.items()}
    segments, t0 = {}, 0
    for r in runs:
        hand.append(r.hand[1:])
        for s in poses:
            poses[s].append(r.poses[s][1:])
        segments[r.skill] = (t0, t0 + len(r.hand) - 1)
        t0 += len(r.hand) - 1
    touching = particles = None
    if all(r.physical is not None for r in runs):
        rows = [*runs[0].physical.touching[:1], *(x for r in runs for x in r.physical.touching[1:])]
        slots = sorted(poses)
        touching = {frozenset((a, b)): np.array([("object-object", a, b) in now
                                                 or ("object-object", b, a) in now
                                                 for now in rows])
                    for i, a in enumerate(slots) for b in slots[i + 1:]}
        last = runs[-1].physical.spheres[-1]
        particles = last if len(last) else None
    return Rollout(np.concatenate(hand), {s: np.concatenate(v) for s, v in poses.items()},
                   segments, dict(geometry), table_z, touching, particles)


@dataclass
class PreparedScene:
    """A new scene, checked solvable: objects, layout, clouds, start, the teacher's runs."""

    task: str
    index: int
    seed: int
    objects: ObjectSet
    object_sets: tuple[int, ...]
    parts: dict[str, LabelledCloud]
    start: ArmState
    grasp: np.ndarray
    reference: dict[str, SkillRun]
    attempts: int
    rejections: dict[str, int]
    skill_parts: dict[str, LabelledCloud] | None = None
    """slot → the scene's cloud labelled with the parts that skills trained on extracted parts
    see (transferred from the demos: :func:`skillprior.perception.part_transfer`); None: such
    skills use ``part_map`` on the ground truth."""

    def describe(self) -> dict[str, Any]:
        return {"objects": {s: c.label or c.name for s, c in self.objects.items()},
                "object_sets": list(self.object_sets), "seed": self.seed,
                "attempts": self.attempts, "rejections": self.rejections}


@dataclass
class SkillOutcome:
    """The verdict on one skill execution (JSON-able through :meth:`row`)."""

    skill: str
    success: bool
    reason: str
    details: dict[str, float]
    started_from: str  # "start" | "learned" (the previous learned skill) | "teacher"
    goal_error_cm: list[float] | None
    steps: int
    detail: str = ""  # what failed: the IK's miss, the contacts that count as collisions
    contacts: list[dict] = field(default_factory=list)  # PhysX contact events during the skill
    physics_steps: int = 0
    hits: list[str] = field(default_factory=list)  # the collisions counted (contact_failures)
    failed_terms: tuple[str, ...] = ()  # the check's terms that failed (Success.failed)

    @property
    def failure(self) -> str | None:
        """Why it failed, with what (:func:`failure_label`); None for a success."""
        return None if self.success else failure_label(self.reason, self.hits,
                                                       self.failed_terms)


def failure_label(reason: str, hits: Sequence[str] = (), failed: Sequence[str] = ()) -> str:
    """A failed skill's reason with what failed, for counting per skill:

    * ``"check: <term>, ..."`` — the check's terms that failed (:attr:`Success.failed`; plain
      ``"check"`` where the check does not name them);
    * ``"collision: <kind>, ..."`` — the kinds of contact that counted, sorted, without the link
      names: ``arm-table``, ``arm-ground``, ``arm-o<k>`` (an arm link on a non-target object),
      ``o<i>-o<j>`` (objects that may not touch), ``table`` (kinematic: an object sunk into the
      table), ``knocked_off:o<k>`` (beside a collision);
    * ``"knocked_off: o<k>, ..."`` — only objects knocked off the table;
    * ``"ik"``, ``"joint_jump"`` — the arm could not follow the path.
    """
    if reason == "check":
        return "check: " + ", ".join(failed) if failed else "check"
    if reason == "knocked_off":
        slots = sorted({h.split(":", 1)[1] for h in hits if h.startswith("knocked_off:")})
        return "knocked_off: " + ", ".join(slots) if slots else "knocked_off"
    if reason == "collision":
        kinds = sorted({h if h.startswith("knocked_off:") else h.split(":", 1)[0] for h in hits})
        return "collision: " + ", ".join(kinds) if kinds else "collision"
    return reason


@dataclass
class Execution:
    """One execution of a task's skills in one scene."""

    scene: PreparedScene
    outcomes: list[SkillOutcome]
    runs: list[SkillRun]
    seconds: float
    physics_steps: int = 0  # PhysX steps during the execution (the kinematic executor: none)


class Executor:
    """Executes skills of one task in new scenes (see the module docstring).

    ``part_map``: for skills trained on extracted parts, slot → per extracted part the index of
    the scene part that stands for it (:func:`skillprior.skill.plan.scene_features`).
    """

    def __init__(self, task: Task | str, config: ExecutionConfig | None = None,
                 demonstrator: DemonstratorConfig | None = None,
                 part_map: Mapping[str, Sequence[int | None]] | None = None) -> None:
        self.task = get_task(task) if isinstance(task, str) else task
        self.config = config or ExecutionConfig()
        self.teacher_config = demonstrator or DemonstratorConfig()
        self.part_map = part_map
        self._teacher: _SceneTeacher | None = None
        self._objects: ObjectSet | None = None
        self._world: PhysicalWorld | None = None
        self._world_objects: ObjectSet | None = None

    # -- scenes --------------------------------------------------------------------------------

    def teacher(self, objects: ObjectSet) -> _SceneTeacher:
        """The scene (and its Kinect) with ``objects`` (kept while the objects stay the same)."""
        if self._teacher is None or self._objects != objects:
            self._teacher = _SceneTeacher(self.task, objects, self.teacher_config)
            self._objects = objects
        return self._teacher

    def world(self, objects: ObjectSet) -> PhysicalWorld:
        """The PhysX scene with ``objects`` (kept while the objects stay the same)."""
        if self._world is None or self._world_objects != objects:
            c = self.config
            self._world = PhysicalWorld(
                self.task, self.teacher(objects).models,
                PhysicsConfig(physics_hz=c.physics_hz, control_hz=c.control_hz),
                self.teacher(objects).table, settle_s=c.settle_s)
            self._world_objects = objects
        return self._world

    def _simulate(self, run: SkillRun, world: PhysicalWorld, last: bool) -> SkillRun:
        """``run``'s joint path played in PhysX (its rows become the measured ones); after the
        task's last skill the world finishes (release if the task does, settle)."""
        physical = world.simulate(run.q, self.config.rate_hz, label=run.skill)
        if last:
            physical = physical.extend(world.finish())
        return SkillRun(run.skill, physical.q, physical.hand, physical.poses, run.problem,
                        run.problem_detail, run.planned_steps, run.goal_offset, run.rule_offset,
                        physical)

    @property
    def kin(self) -> ArmKinematics:
        """The right arm, torso pinned as the demonstrator pins it."""
        return arm_kinematics("right", self.teacher_config.torso_lift)

    def prepare(self, seed: int, index: int = 0, objects: ObjectSet | None = None,
                object_sets: tuple[int, ...] | None = None) -> PreparedScene:
        """A new scene from ``seed``: objects (drawn unless given), a layout, the objects'
        clouds, the arm's start, and the teacher's run of every skill (all must succeed; else
        the layout is drawn again, up to ``max_attempts`` times, then RuntimeError)."""
        rng = np.random.default_rng(seed)
        if objects is None:
            objects, object_sets = draw_objects(self.task, rng, self.config.new_combinations)
        teacher = self.teacher(objects)
        rejections: Counter[str] = Counter()
        for attempt in range(1, self.config.max_attempts + 1):
            try:
                layout = self.task.sample_layout(teacher.geometry, rng)
            except LayoutRejected:
                rejections["layout"] += 1
                continue
            q0 = self._initial_q(layout.hand)
            if q0 is None:
                rejections["ik_start"] += 1
                continue
            try:
                parts = self._clouds(teacher, layout, rng)
            except DemoError:
                rejections["capture"] += 1
                continue
            hand0 = self.kin.matrix(torch.as_tensor(q0)).numpy()
            start = ArmState(q0, hand0, {"o1": hand0 @ layout.grasp, **layout.poses})
            reference, problem = self._reference(teacher, parts, start, layout.grasp)
            if problem:
                rejections[problem] += 1
                continue
            return PreparedScene(self.task.name, index, int(seed), objects,
                                 tuple(object_sets or ()), parts, start, layout.grasp,
                                 reference, attempt, dict(sorted(rejections.items())))
        raise RuntimeError(f"{self.task.name}: no usable scene in {self.config.max_attempts} "
                           f"layouts from seed {seed} (objects {objects.describe()}); "
                           f"rejections: {dict(rejections)}")

    def _clouds(self, teacher: _SceneTeacher, layout, rng) -> dict[str, LabelledCloud]:
        if self.config.clouds == "kinect":
            clouds = teacher.capture(layout, rng)
            return {s: LabelledCloud(c["points"], c["gt_part"], teacher.models[s].part_names)
                    for s, c in clouds.items()}
        out = {}
        for s, m in teacher.models.items():
            pts, _, part = m.sample_points(self.config.mesh_points, rng)
            out[s] = LabelledCloud(pts, part.astype(np.int64), m.part_names)
        return out

    def _initial_q(self, hand: np.ndarray) -> np.ndarray | None:
        t = self.teacher_config
        q_ready = self.kin.limits.clamp(torch.tensor(
            [DEFAULT_JOINTS[j] for j in self.kin.joint_names], dtype=self.kin.dtype))
        res = solve_ik(self.kin, torch.as_tensor(hand[None, :3, 3]),
                       torch.as_tensor(quat_wxyz(hand[None, :3, :3])), q_init=q_ready,
                       position_tol=t.position_tol, orientation_tol=t.orientation_tol,
                       restarts=t.ik_restarts)
        return res.q[0].numpy() if res.all_success else None

    def _context(self, skill: str, parts, state: ArmState, grasp, geometry) -> SkillContext:
        features = PartFeatures.from_clouds(parts, state.poses, state.hand[:3, 3], self.task)
        return SkillContext(skill, features, state.hand, dict(state.poses), grasp,
                            dict(geometry), self.task.table_z)

    def _teacher_path(self, ctx: SkillContext) -> tuple[np.ndarray, np.ndarray]:
        """The teacher's noise-free hand path (N, 4, 4) for ctx.skill, and the rule's offset."""
        offset = self.task.rules[ctx.skill].mean(ctx.features)
        rng = np.random.default_rng(0)
        waypoints = self.task.waypoints(ctx, ctx.hand[:3, 3] + offset, rng)
        path, _ = plan_path(ctx.hand, waypoints, rng, self.config.rate_hz, 0.0, 0.0)
        return path, offset

    def _reference(self, teacher: _SceneTeacher, parts, start: ArmState, grasp
                   ) -> tuple[dict[str, SkillRun], str]:
        """The teacher's runs of all skills from ``start``; "" or why the scene is unusable."""
        runs, state = {}, start
        world = None
        if self.config.physics:
            world = self.world(self._objects)
            world.start(start.q, start.poses)
        for i, skill in enumerate(self.task.skills):
            ctx = self._context(skill, parts, state, grasp, teacher.geometry)
            path, offset = self._teacher_path(ctx)
            run = self._follow(ctx, state.q, path)
            run.goal_offset = run.rule_offset = offset
            if run.problem != "ok":
                return runs, f"teacher_{run.problem}"
            if world is not None:
                run = self._simulate(run, world, last=i + 1 == len(self.task.skills))
            runs[skill] = run
            state = run.end
        for i, skill in enumerate(self.task.skills):
            verdict, hits = self._judge(skill, [runs[s] for s in self.task.skills[:i + 1]],
                                        teacher.geometry)
            if hits:
                return runs, "teacher_collision"
            if not verdict:
                return runs, "teacher_check"
        return runs, ""

    def _follow(self, ctx: SkillContext, q_start: np.ndarray, path: np.ndarray,
                chunk: int = 15) -> SkillRun:
        """The arm along ``path`` (N, 4, 4; path[0] is the start) by IK from the joints
        ``q_start``; stops at the first target missed or joint jump (the run ends there)."""
        c = self.config
        q_start = np.asarray(q_start, dtype=np.float64)
        targets = path[1:]
        pos = torch.as_tensor(targets[:, :3, 3])
        quat = torch.as_tensor(quat_wxyz(targets[:, :3, :3]))
        qs, prev, problem, detail = [], torch.as_tensor(q_start), "ok", ""
        for a in range(0, len(targets), chunk):
            res = track_ik(self.kin, pos[a:a + chunk], quat[a:a + chunk], q_start=prev,
                           position_tol=c.position_tol, orientation_tol=c.orientation_tol,
                           restarts=0)
            ok = res.success.numpy()
            if not ok.all():
                bad = int(np.argmin(ok))
                qs.append(res.q[:bad].numpy())
                oerr = float(res.orientation_error[bad])
                detail = (f"step {a + bad + 1} of {len(targets)}: target "
                          f"{np.round(pos[a + bad].numpy(), 3).tolist()} missed by "
                          f"{100 * float(res.position_error[bad]):.1f} cm, "
                          f"{math.degrees(oerr):.1f} deg")
                problem = "ik"
                break
            qs.append(res.q.numpy())
            prev = res.q[-1]
        q = np.concatenate([q_start[None], *qs]) if qs else q_start[None]
        steps = np.abs(np.diff(q, axis=0))
        if len(steps) and steps.max() > c.max_joint_step:
            t, j = np.unravel_index(np.argmax(steps), steps.shape)
            detail = (f"joint {self.kin.joint_names[j]} jumps by {steps[t, j]:.3f} rad at step "
                      f"{t + 1}")
            problem, q = "joint_jump", q[:t + 1]
        hand = self.kin.matrix(torch.as_tensor(q)).numpy()
        poses = self.task.replay_objects(ctx, hand)
        return SkillRun(ctx.skill, q, hand, poses, problem, detail, len(targets))

    def _judge(self, skill: str, runs: Sequence[SkillRun], geometry
               ) -> tuple[Success, list[str]]:
        """The skill's check on the rollout of ``runs`` (the last one is ``skill``'s) and what
        collided during it: in PhysX the contacts that count
        (:func:`~skillprior.sim.execute.physx_world.contact_failures`: an arm link on the table or a
        non-target object, objects that may not touch, ``knocked_off:<slot>``), kinematically
        the object pairs whose boxes overlap and ``table`` for an object sunk into it."""
        rollout = stitch(runs, geometry, self.task.table_z)
        verdict = self.task.judge(skill, rollout)
        allowed = self.task.contacts.get(skill, frozenset())
        if runs[-1].physical is not None:
            hits = contact_failures(runs[-1].physical, sorted(allowed), self.task.table_z)
            return verdict, hits
        hits, depth = collisions(rollout, rollout.segments[skill], allowed,
                                 self.config.overlap_tol)
        if depth > self.config.table_tol:
            hits.append("table")
        verdict.details = {**verdict.details, "below_table": depth}
        return verdict, hits

    # -- learned skills ------------------------------------------------------------------------

    def _skill_features(self, ctx: SkillContext, skill, scene: PreparedScene
                        ) -> tuple[np.ndarray, list[str]]:
        """The features (M,) and names a skill sees at ctx: a skill trained on extracted parts
        (``metadata["parts"]``) on the scene's transferred parts (else ``part_map`` onto the
        ground truth); any other skill (oracle, the rule) on the task's ground-truth parts."""
        extracted = skill.metadata.get("parts") == "extracted"
        if extracted and scene.skill_parts is not None:
            return scene_features(ctx.hand[:3, 3], scene.skill_parts, ctx.poses)
        task_parts = {s: self.task.feature_parts(s, scene.parts[s]) for s in self.task.slots}
        return scene_features(ctx.hand[:3, 3], task_parts, ctx.poses,
                              self.part_map if extracted else None)

    def _learned_path(self, ctx: SkillContext, plan: SkillPlan, scene: PreparedScene
                      ) -> tuple[np.ndarray, np.ndarray]:
        """The skill's hand path (N, 4, 4) from ctx.hand, and its goal offset (3,)."""
        skill, c = plan.skill, self.config
        if list(skill.components) != list(COMPONENTS):
            raise ValueError(f"skill {ctx.skill!r} has components {skill.components}, "
                             f"expected {list(COMPONENTS)}")
        values, names = self._skill_features(ctx, skill, scene)
        if names != list(skill.feature_names):
            raise ValueError(f"skill {ctx.skill!r}: the scene's features {names[:4]}... "
                             f"({len(names)}) are not the skill's {skill.feature_names[:4]}... "
                             f"({len(skill.feature_names)})")
        with torch.no_grad():
            shape = skill.shape_parameters(torch.as_tensor(values))
            n, horizon = rollout_grid(plan.duration, c.settle, c.rate_hz)  # as the export's
            t, y, _ = dmp_rollout(shape, torch.as_tensor(ctx.hand[:3, 3]),
                                  torch.tensor(float(plan.duration), dtype=torch.float64), n,
                                  skill.constants, horizon=horizon)
        s = t.numpy() / plan.duration
        if c.orientation == "task":
            teacher, _ = self._teacher_path(ctx)
            times = np.arange(len(teacher), dtype=np.float64)
            rel = OrientationPath.from_paths([(times, teacher[:, :3, :3])])(s)
        else:
            rel = plan.orientation(s)
        path = np.tile(np.eye(4), (n, 1, 1))
        path[:, :3, :3] = rel @ ctx.hand[:3, :3]
        path[:, :3, 3] = y.numpy()
        path[0] = ctx.hand
        return path, shape[:, 0].numpy()

    def execute(self, scene: PreparedScene, plans: Mapping[str, SkillPlan]) -> Execution:
        """Run the task's skills in order in ``scene`` (see the module docstring)."""
        tic = time.perf_counter()
        teacher = self.teacher(scene.objects)
        skills = self.task.skills
        missing = [s for s in skills if s not in plans]
        if missing:
            raise ValueError(f"{self.task.name}: no plan for skills {missing}")
        outcomes, used, state, origin = [], [], scene.start, "start"
        learned_runs = []
        world = self.world(scene.objects) if self.config.physics else None
        steps0 = world.physics_steps if world is not None else 0
        if world is not None:
            world.start(state.q, state.poses)
        for i, skill in enumerate(skills):
            ctx = self._context(skill, scene.parts, state, scene.grasp, teacher.geometry)
            path, offset = self._learned_path(ctx, plans[skill], scene)
            run = self._follow(ctx, state.q, path)
            steps = len(run.hand) - 1  # path samples the arm was sent along
            if world is not None:
                run = self._simulate(run, world, last=i + 1 == len(skills))
            run.goal_offset = offset
            run.rule_offset = self.task.rules[skill].mean(ctx.features)
            verdict, hits = self._judge(skill, [*used, run], teacher.geometry)
            if run.problem != "ok":
                ok, reason = False, run.problem
            elif hits and self.config.collisions == "fail":
                ok = False
                reason = ("knocked_off" if all(h.startswith("knocked_off") for h in hits)
                          else "collision")
            else:
                ok, reason = bool(verdict.ok), "ok" if verdict.ok else "check"
            details = {k: float(v) for k, v in verdict.details.items()}
            if hits:
                details["collisions"] = float(len(hits))
            error = 100.0 * (run.goal_offset - run.rule_offset)
            detail = "; ".join([x for x in (run.problem_detail, ", ".join(hits)) if x])
            physical = run.physical
            outcomes.append(SkillOutcome(
                skill, ok, reason, details, origin, [round(float(v), 3) for v in error],
                steps, detail, [] if physical is None else physical.events,
                0 if physical is None else physical.physics_steps, list(hits),
                tuple(verdict.failed)))
            if detail:
                log.info("%s #%d %s: %s %s", self.task.name, scene.index, skill, reason, detail)
            learned_runs.append(run)
            if i + 1 < len(skills):
                if ok:
                    used.append(run)
                    state, origin = run.end, "learned"
                else:  # the paper: the next skill starts from a prep state the teacher makes
                    used = [scene.reference[s] for s in skills[:i + 1]]
                    state, origin = used[-1].end, "teacher"
                    if world is not None:
                        world.start(state.q, state.poses)
        steps = world.physics_steps - steps0 if world is not None else 0
        return Execution(scene, outcomes, learned_runs, time.perf_counter() - tic, steps)

    # -- pictures ------------------------------------------------------------------------------

    def save_strip(self, execution: Execution, index: int, path: str | Path,
                   title: str | None = None) -> Path | None:
        """A PNG of skill ``index`` of ``execution``: its first, contact and last frame from the
        head camera (:func:`skillprior.sim.execute.physx_world.save_strip`), or None for a
        kinematic run.
        Call it right after :meth:`execute` (the PhysX scene is re-posed to draw it)."""
        run = execution.runs[index]
        if run.physical is None:
            return None
        world = self.world(execution.scene.objects)
        allowed = sorted(self.task.contacts.get(run.skill, frozenset()))
        return save_strip(world, run.physical, path, allowed, title)

    def save_png(self, scene: PreparedScene, state: ArmState, path: str | Path,
                 title: str | None = None) -> Path:
        """Render ``state`` (arm and objects) with the head Kinect to a PNG."""
        teacher = self.teacher(scene.objects)
        s = teacher.scene
        joints = dict(zip(self.kin.joint_names, map(float, state.q), strict=True))
        s.set_joint_positions({**DEFAULT_JOINTS, **joints})
        for slot, T in state.poses.items():
            s.set_object_pose(slot, T)
        return s.save_png(path, title=title)

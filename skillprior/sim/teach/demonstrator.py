"""The kinaesthetic teacher: scripted demonstrations of a task with the simulated PR2.

One :class:`Demonstrator` per task and object set (it owns a SAPIEN :class:`TableScene` with the
set's objects, one per slot). ``demonstrate(seed)`` records one demonstration:

1. **Layout.** The task samples the object poses on the table (positions within reach, yaw) and
   the hand's start pose with o1 in the hand (``Task.sample_layout``), from
   ``numpy.random.default_rng(seed)``.
2. **Object models.** The head Kinect models each object in its own frame: the object stands
   alone on the table (the others and both arms out of the way) and is shown upright from two
   sides and upside down from two more, so that every part (bottoms included) is seen; the views
   are fused (:func:`~skillprior.sim.world.render.fuse_object_views`, 5 mm voxels, normals). Each
   point
   gets its ground-truth part from the nearest of 20 000 points sampled on the mesh (cKDTree).
3. **Skills, in order.** At the skill's first step the part features are computed from those
   clouds (:class:`~skillprior.sim.tasks.features.PartFeatures`: boxes in the task frame, origin at
   the hand); the hand's goal is the task's rule plus the teacher's error (a few mm); the task
   adds via points that depend on the objects (heights over the objects' tops, strokes relative
   to their sizes) and gives each segment a duration that grows with its length
   (:mod:`skillprior.sim.tasks.motion`). The hand path is a minimum-jerk-like quintic through
   the way points (or an arc about a pivot); the whole skill is slowed or sped up by a pace
   factor drawn per demo (±15 %: the same shape in normalised time) and each segment's
   duration varies by ±8 %, with a smooth few-mm wobble between way points, sampled at 30 Hz.
4. **Arm.** The torso lift stays at 0.15 m (a PR2's torso is not moved by hand; it carries the
   head camera); the 7 arm joints follow by IK (:func:`~skillprior.robot.track_ik`, each step
   from the previous solution, within 0.5 mm and 0.01 rad). A missed target or a joint jump
   (> 0.15 rad between samples) raises and the demo's scene is drawn again: no bad pose is ever
   recorded. ``hand_pos`` / ``hand_quat`` are the forward kinematics of the recorded joints.
5. **Objects.** o1 moves rigidly with the recorded hand; other objects follow the task's script
   (a pushed block); objects must not overlap (except pairs the task allows to touch) nor sink
   into the table, and the task's success check must pass, else the scene is drawn again.
6. **The head Kinect** (``perceive``, on by default): the accepted demonstration is replayed
   kinematically and the head camera renders it at ``kinect_hz`` (1 Hz) and at every skill
   segment's first and last sample (so the first and last sample of the demo), plus o1's first
   capture view (alone on the table): a :class:`~skillprior.data.frames.DemoFrames`, noise-free.
   ``demonstrate``'s ``perception`` (the generate app's,
   :func:`skillprior.apps.generate.perceive`) turns them into what the robot perceived, stored
   in the demo (``Demo.kinect``, ``ObjectTrack.perceived``), or raises :class:`DemoError` to
   reject the layout (e.g. a held object without a segment: "perception"); the seconds of both
   go to ``DemoInfo.perception_s``. The perception has its own random streams (from the demo's
   seed), so a demo is the same with and without it.

The result is a :class:`~skillprior.data.Demo`, a :class:`DemoInfo` (rule and
demonstrated goal per skill, success details, how many layouts were rejected and why) and the
demo's :class:`~skillprior.data.frames.DemoFrames` (None with ``perceive`` off).

Reading a recorded demo back (from the dataset file, no renderer needed):
:func:`skill_features` (the task-frame part features at a skill's start, from the demo's clouds
and poses), :func:`rule_residuals` (demonstrated goal − rule, per skill), :func:`demo_rollout`
and :func:`check_demo` (the task's success check on the recorded poses).
"""

from __future__ import annotations

import functools
import logging
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from skillprior.data import Demo, ObjectTrack
from skillprior.data.affordance import LabelledCloud
from skillprior.data.frames import DemoFrames
from skillprior.geometry import pose, poses_to_xyzwxyz, quat_wxyz, xyzwxyz_to_poses
from skillprior.robot import IKError, solve_ik, track_ik
from skillprior.robot.kinematics import ArmKinematics, JointLimits
from skillprior.sim.tasks.features import PartFeatures
from skillprior.sim.tasks.object_geometry import Geometry, place_pose
from skillprior.sim.tasks.outcomes import Success
from skillprior.sim.tasks.rollouts import (
    Layout,
    LayoutRejected,
    Rollout,
    SkillContext,
    Waypoint,
    min_jerk,
)
from skillprior.sim.tasks.task import Task
from skillprior.sim.world.render import fuse_object_views
from skillprior.sim.world.scene import DEFAULT_JOINTS, SceneObject, TableScene, TableSpec

log = logging.getLogger(__name__)

TUCKED_RIGHT_ARM = {
    "r_shoulder_pan_joint": -0.06,
    "r_shoulder_lift_joint": 1.25,
    "r_upper_arm_roll_joint": -1.79,
    "r_elbow_flex_joint": -1.68,
    "r_forearm_roll_joint": 1.73,
    "r_wrist_flex_joint": -0.10,
    "r_wrist_roll_joint": 0.09,
}
"""The right arm tucked (mirror of the scene's tucked left arm): out of the camera's view."""

CAPTURE_VIEWS = ((False, 0.0), (False, math.pi), (True, math.pi / 2), (True, -math.pi / 2))
"""(upside down, extra yaw) of the poses an object is shown to the head Kinect in."""

SLOT_COLOURS = {
    "o1": (0.85, 0.33, 0.25, 1.0),
    "o2": (0.25, 0.45, 0.85, 1.0),
    "o3": (0.30, 0.68, 0.35, 1.0),
}
OTHER_COLOUR = (0.60, 0.55, 0.45, 1.0)
"""The colour of the slots after o3 (a task with more objects)."""
_PARKED = pose(None, (0.0, 0.0, -5.0))  # below the floor, out of every view
_LIVE_SCENE: list[TableScene] = []
"""The newest scene, kept alive: while one scene lives, a new scene's first picture does not
recompile the renderer's shaders (~6 s on lavapipe)."""


Perception = Callable[[Demo, DemoFrames], None]
"""``perception(demo, frames)``: what the robot perceives of ``demo`` from its head-Kinect
``frames``, stored in ``demo``; raises :class:`DemoError` to reject the demo's layout."""


class DemoError(RuntimeError):
    """A demonstration could not be recorded (its scene is then drawn again)."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class DemonstratorConfig:
    """Settings of the teacher (all lengths in metres)."""

    rate_hz: float = 30.0
    torso_lift: float | None = 0.15  # held fixed (a PR2's torso is not moved by hand); None: free
    duration_jitter: float = 0.08  # each segment's duration × U(1 − j, 1 + j)
    pace_spread: float = 0.15  # every segment of a skill × one U(1 − p, 1 + p) (the demo's pace)
    wobble_sd: float = 0.0015  # smooth deviation between way points (per axis, per mode)
    position_tol: float = 5e-4  # IK
    orientation_tol: float = 1e-2  # IK (rad)
    ik_restarts: int = 8  # for the start pose (the path is tracked without restarts)
    max_joint_step: float = 0.15  # rad (or m for the torso) between consecutive samples
    max_attempts: int = 30  # layouts drawn before giving up
    voxel: float = 0.005  # object models
    label_samples: int = 20_000  # mesh points for the nearest-neighbour part labels
    overlap_tol: float = 0.003  # boxes of objects that may not touch may overlap this much
    below_table_tol: float = 0.005
    perceive: bool = True  # the head Kinect during the demo (step 6 of the module docstring)
    kinect_hz: float = 1.0  # its frame rate (plus every skill segment's first and last sample)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class DemoInfo:
    """What else the teacher knows about a recorded demo (JSON-able)."""

    goals: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    success: dict[str, float] = field(default_factory=dict)
    attempts: int = 1
    rejections: dict[str, int] = field(default_factory=dict)
    perception_s: float = 0.0  # wall seconds of step 6 (render, then the perception)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


# --------------------------------------------------------------------------------------------
# Hand paths
# --------------------------------------------------------------------------------------------


def _quintic(p0, p1, v0, v1, s):
    """Quintic Hermite from p0 to p1 with end velocities v0, v1 (per unit s), zero accelerations;
    with v0 = v1 = 0 it is the minimum-jerk profile."""
    s = s[:, None]
    h00 = 1 - 10 * s**3 + 15 * s**4 - 6 * s**5
    h10 = s - 6 * s**3 + 8 * s**4 - 3 * s**5
    h11 = -4 * s**3 + 7 * s**4 - 3 * s**5
    h01 = 10 * s**3 - 15 * s**4 + 6 * s**5
    return h00 * p0 + h10 * v0 + h11 * v1 + h01 * p1


def plan_path(start: np.ndarray, waypoints: list[Waypoint], rng: np.random.Generator,
              rate_hz: float = 30.0, duration_jitter: float = 0.08,
              wobble_sd: float = 0.0015, pace_spread: float = 0.0
              ) -> tuple[np.ndarray, list[int]]:
    """The hand path from ``start`` (4, 4) through ``waypoints``, sampled at ``rate_hz``.

    Returns poses (N, 4, 4) (the first is ``start``) and the sample index of each way point.
    Timing: way point i is reached ``duration_i · p · u_i`` seconds after the previous one, with
    one pace factor ``p ~ U(1 − pace_spread, 1 + pace_spread)`` for the whole path (a quicker or
    slower demonstration: the same shape in normalised time) and ``u_i ~ U(1 − duration_jitter,
    1 + duration_jitter)`` per segment; each segment gets at least 2 samples.
    Positions follow quintic Hermite segments (velocity at a way point that is not a stop: the
    mean of its neighbouring segments' mean velocities; zero acceleration at way points);
    orientations turn about a fixed axis with the minimum-jerk profile. A way point with a
    ``pivot`` moves the hand on the arc about it instead, drifting to its ``pos``. Each segment
    adds a smooth wobble that vanishes (with its velocity and acceleration) at the way points.
    """
    if not waypoints:
        raise ValueError("a path needs at least one way point")
    for name, v in (("duration_jitter", duration_jitter), ("pace_spread", pace_spread)):
        if not 0.0 <= v < 1.0:
            raise ValueError(f"{name}: must lie in [0, 1), got {v!r}")
    if not rate_hz > 0:
        raise ValueError(f"rate_hz: must be > 0, got {rate_hz!r}")
    bad = [i for i, wp in enumerate(waypoints) if not wp.duration > 0]
    if bad:
        raise ValueError(f"waypoints: duration must be > 0 s, way point {bad[0]} has "
                         f"{waypoints[bad[0]].duration!r}")
    p = [np.asarray(start[:3, 3], float)]
    R = [np.asarray(start[:3, :3], float)]
    for wp in waypoints:
        p.append(np.asarray(wp.pos, float))
        R.append(R[-1] if wp.rot is None else np.asarray(wp.rot, float))
    pace = rng.uniform(1 - pace_spread, 1 + pace_spread) if pace_spread else 1.0
    n = [max(2, round(wp.duration * pace
                      * rng.uniform(1 - duration_jitter, 1 + duration_jitter) * rate_hz))
         for wp in waypoints]
    d = [k / rate_hz for k in n]
    v = [np.zeros(3) for _ in p]
    for i in range(1, len(waypoints)):
        wp, nxt = waypoints[i - 1], waypoints[i]
        if not (wp.stop or wp.pivot is not None or nxt.pivot is not None):
            v[i] = 0.5 * ((p[i] - p[i - 1]) / d[i - 1] + (p[i + 1] - p[i]) / d[i])
    frames = [np.asarray(start, float)[None]]
    index, total = [], 0
    for i, wp in enumerate(waypoints):
        s = np.arange(1, n[i] + 1) / n[i]
        sig = min_jerk(s)
        rel = Rotation.from_matrix(R[i + 1] @ R[i].T).as_rotvec()
        turn = Rotation.from_rotvec(sig[:, None] * rel).as_matrix()  # (n, 3, 3)
        if wp.pivot is not None:
            c = np.asarray(wp.pivot, float)
            arc = c + np.einsum("nij,j->ni", turn, p[i] - c)
            end = c + Rotation.from_rotvec(rel).as_matrix() @ (p[i] - c)
            pos = arc + sig[:, None] * (p[i + 1] - end)
        else:
            pos = _quintic(p[i], p[i + 1], v[i] * d[i], v[i + 1] * d[i], s)
        scale = np.broadcast_to(np.asarray(wp.wobble, float), (3,))
        a1, a2 = rng.normal(0.0, wobble_sd, (2, 3)) * scale
        bump = 64 * s**3 * (1 - s) ** 3
        pos = pos + (a1 + 2 * a2 * (1 - 2 * s)[:, None]) * bump[:, None]
        seg = np.tile(np.eye(4), (n[i], 1, 1))
        seg[:, :3, :3] = turn @ R[i]
        seg[:, :3, 3] = pos
        frames.append(seg)
        total += n[i]
        index.append(total)
    return np.concatenate(frames), index


# --------------------------------------------------------------------------------------------
# Recorded demos
# --------------------------------------------------------------------------------------------


def skill_features(demo: Demo, skill: str, task: Task | None = None) -> PartFeatures:
    """The part features at the start of ``skill`` of a recorded demo (see the task docs):
    the whole objects, their catalogue parts and, given ``task``, its affordance parts."""
    s, _ = demo.segments[skill]
    parts = {slot: LabelledCloud(o.points, o.gt_part, tuple(o.part_names))
             for slot, o in demo.objects.items()}
    poses = {slot: xyzwxyz_to_poses(o.pose[s:s + 1])[0] for slot, o in demo.objects.items()}
    return PartFeatures.from_clouds(parts, poses, demo.hand_pos[s], task)


def rule_residuals(task: Task, demo: Demo) -> dict[str, np.ndarray]:
    """skill → (3,) demonstrated goal (hand displacement over the skill) − the rule's value."""
    out = {}
    for skill in task.skills:
        s, e = demo.segments[skill]
        shown = demo.hand_pos[e] - demo.hand_pos[s]
        out[skill] = shown - task.rules[skill].mean(skill_features(demo, skill, task))
    return out


def demo_rollout(task: Task, demo: Demo) -> Rollout:
    """The recorded hand and object poses as a :class:`Rollout` (objects rebuilt from the
    task's declaration of the demo's object set)."""
    hand = xyzwxyz_to_poses(np.concatenate([demo.hand_pos, demo.hand_quat], axis=1))
    choices = dict(task.object_sets[demo.object_set].items())
    return Rollout(
        hand=hand,
        poses={slot: xyzwxyz_to_poses(o.pose) for slot, o in demo.objects.items()},
        segments=dict(demo.segments),
        geometry={slot: Geometry(choices[slot].build()) for slot in demo.objects},
        table_z=task.table_z,
    )


def check_demo(task: Task, demo: Demo) -> Success:
    """The task's success check on a recorded demo."""
    return task.success(demo_rollout(task, demo))


# --------------------------------------------------------------------------------------------
# The demonstrator
# --------------------------------------------------------------------------------------------


def environment_spec(table: TableSpec) -> dict[str, dict[str, Any]]:
    """The static environment of a scene as a task file records it (``attrs["environment"]``):
    the table, an axis-aligned box in ``base_link`` whose faces other than its bottom (on the
    floor) are surfaces (see :mod:`skillprior.perception.environment`)."""
    return {"table": {"shape": "box", "frame": "base_link",
                      "centre": [float(v) for v in table.centre],
                      "size": [float(v) for v in 2.0 * table.half_size],
                      "faces": ["+z", "-x", "+x", "-y", "+y"]}}


@functools.cache
def arm_kinematics(arm: str = "right", torso_lift: float | None = 0.15) -> ArmKinematics:
    """The arm's kinematics for the teacher: torso lift pinned at ``torso_lift`` (its limits
    collapse to that value, so IK moves only the 7 arm joints), or free when None."""
    kin = ArmKinematics(arm)
    if torso_lift is not None:
        i = kin.joint_names.index("torso_lift_joint")
        lower, upper = kin.limits.lower.clone(), kin.limits.upper.clone()
        if not lower[i] <= torso_lift <= upper[i]:
            raise ValueError(f"torso_lift {torso_lift} outside [{lower[i]}, {upper[i]}]")
        lower[i] = upper[i] = torso_lift
        kin.limits = JointLimits(lower, upper, kin.limits.continuous)
    return kin


def _yaw(T: np.ndarray) -> float:
    return math.atan2(T[1, 0], T[0, 0])


class Demonstrator:
    """Records demonstrations of ``task`` with its object set ``object_set`` (0, 1 or 2).

    >>> from skillprior.sim.tasks import get_task
    >>> from skillprior.apps.generate import perceive
    >>> demo, info, frames = Demonstrator(get_task("place"), 0).demonstrate(1, perceive)
    """

    def __init__(self, task: Task, object_set: int, config: DemonstratorConfig | None = None,
                 arm: str = "right") -> None:
        if arm != "right":
            raise ValueError("the tasks are scripted for the right arm")
        self.task = task
        self.object_set = int(object_set)
        self.config = config or DemonstratorConfig()
        self.arm = arm
        self.kin = arm_kinematics(arm, self.config.torso_lift)
        self.choices = dict(task.object_sets[self.object_set].items())
        self.models = {slot: c.build() for slot, c in self.choices.items()}
        self.geometry = {slot: Geometry(m) for slot, m in self.models.items()}
        self.table = TableSpec(top_z=task.table_z)
        self.q_ready = self.kin.limits.clamp(torch.tensor(
            [DEFAULT_JOINTS[j] for j in self.kin.joint_names], dtype=self.kin.dtype))
        self._scene: TableScene | None = None
        self._part_samples: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def environment(self) -> dict[str, dict[str, Any]]:
        """The scene's static environment (the table), as :func:`environment_spec` gives it."""
        return environment_spec(self.table)

    @property
    def scene(self) -> TableScene:
        """The SAPIEN scene (built on first use: it needs a renderer)."""
        if self._scene is None:
            objects = [SceneObject(slot, m.mesh, _PARKED,
                                   rgba=SLOT_COLOURS.get(slot, OTHER_COLOUR))
                       for slot, m in self.models.items()]
            self._scene = TableScene(objects, table=self.table)
            _LIVE_SCENE[:] = [self._scene]
        return self._scene

    # -- one demonstration ---------------------------------------------------------------------

    def demonstrate(self, seed: int, perception: Perception | None = None
                    ) -> tuple[Demo, DemoInfo, DemoFrames | None]:
        """Record one demonstration from ``seed`` (drawing new layouts until one works).

        With ``perceive`` on, each recorded demo's frames go to ``perception`` (when given),
        which may reject the layout; returns the demo, its info and its frames (None with
        ``perceive`` off)."""
        rng = np.random.default_rng(seed)
        rejections: Counter[str] = Counter()
        for attempt in range(1, self.config.max_attempts + 1):
            try:
                layout = self.task.sample_layout(self.geometry, rng)
                demo, info, frames = self._record(layout, rng, seed, perception)
            except LayoutRejected as err:
                rejections["layout"] += 1
                log.debug("%s/%d: layout rejected: %s", self.task.name, seed, err)
                continue
            except DemoError as err:
                rejections[err.reason] += 1
                log.debug("%s/%d: attempt %d rejected: %s", self.task.name, seed, attempt, err)
                continue
            info.attempts = attempt
            info.rejections = dict(sorted(rejections.items()))
            return demo, info, frames
        raise RuntimeError(
            f"{self.task.name} (object set {self.object_set}, seed {seed}): no usable "
            f"demonstration in {self.config.max_attempts} layouts; rejections: "
            f"{dict(rejections)}")

    def _record(self, layout: Layout, rng: np.random.Generator, seed: int,
                perception: Perception | None) -> tuple[Demo, DemoInfo, DemoFrames | None]:
        cfg = self.config
        clouds = self.capture(layout, rng)
        parts = {slot: LabelledCloud(c["points"], c["gt_part"], self.models[slot].part_names)
                 for slot, c in clouds.items()}
        q_prev = self._initial_configuration(layout.hand)
        start = self.kin.matrix(torch.as_tensor(q_prev)).numpy()  # the hand as the arm holds it
        hand_T = [start[None]]
        joints = [q_prev[None]]
        object_T = {slot: [T[None]] for slot, T in layout.poses.items()}
        object_T["o1"] = [(start @ layout.grasp)[None]]
        segments: dict[str, tuple[int, int]] = {}
        info = DemoInfo()
        t0 = 0
        for skill in self.task.skills:
            hand_now = hand_T[-1][-1]
            poses_now = {slot: T[-1][-1] for slot, T in object_T.items()}
            features = PartFeatures.from_clouds(parts, poses_now, hand_now[:3, 3], self.task)
            ctx = SkillContext(skill, features, hand_now, poses_now, layout.grasp,
                               self.geometry, self.task.table_z)
            rule = self.task.rules[skill]
            rule_goal = rule.mean(features)
            shown_goal = rule.sample(features, rng)
            waypoints = self.task.waypoints(ctx, hand_now[:3, 3] + shown_goal, rng)
            path, _ = plan_path(hand_now, waypoints, rng, cfg.rate_hz, cfg.duration_jitter,
                                cfg.wobble_sd, cfg.pace_spread)
            # the path's first sample is the hand now (the previous skill's last sample)
            q = np.concatenate([q_prev[None], self._follow(path[1:], q_prev)])
            hand = self.kin.matrix(torch.as_tensor(q)).numpy()
            moved = self.task.move_objects(ctx, hand)
            hand_T.append(hand[1:])
            joints.append(q[1:])
            for slot in object_T:
                object_T[slot].append(moved[slot][1:])
            t1 = t0 + len(path) - 1
            segments[skill] = (t0, t1)
            realised = hand[-1, :3, 3] - hand[0, :3, 3]
            info.goals[skill] = {"rule": rule_goal.tolist(), "demonstrated": realised.tolist()}
            t0, q_prev = t1, q[-1]
        hand_all = np.concatenate(hand_T)
        q_all = np.concatenate(joints)
        poses = {slot: np.concatenate(T) for slot, T in object_T.items()}
        self._check_objects(poses, segments)
        rollout = Rollout(hand_all, poses, segments, self.geometry, self.task.table_z)
        verdict = self.task.success(rollout)
        if not verdict:
            raise DemoError("success", f"the success check failed: {verdict.details}")
        info.success = {k: float(v) for k, v in verdict.details.items()}
        demo = Demo(
            time=np.arange(len(q_all)) / cfg.rate_hz,
            joint_pos=q_all,
            hand_pos=hand_all[:, :3, 3].copy(),
            hand_quat=quat_wxyz(hand_all[:, :3, :3]),
            objects={
                slot: ObjectTrack(
                    name=self.choices[slot].name, role=self.choices[slot].role,
                    pose=poses_to_xyzwxyz(poses[slot]), points=clouds[slot]["points"],
                    normals=clouds[slot]["normals"], gt_part=clouds[slot]["gt_part"],
                    part_names=list(self.models[slot].part_names))
                for slot in self.task.slots
            },
            segments=segments,
            object_set=self.object_set,
            arm=self.arm,
            seed=int(seed),
            joint_names=list(self.kin.joint_names),
        )
        frames = None
        if cfg.perceive:
            start_s = time.perf_counter()
            frames = self._frames(demo, hand_all, poses, clouds)
            if perception is not None:
                perception(demo, frames)
            info.perception_s = time.perf_counter() - start_s
        return demo, info, frames

    # -- the head Kinect during the demo -------------------------------------------------------

    def kinect_indices(self, n_samples: int, segments: dict[str, tuple[int, int]]) -> list[int]:
        """Sample indices the head Kinect renders: every ``rate_hz / kinect_hz`` samples from 0,
        and every segment's first and last sample."""
        cfg = self.config
        if not cfg.kinect_hz > 0:
            raise ValueError(f"kinect_hz must be > 0, got {cfg.kinect_hz!r}")
        step = max(1, round(cfg.rate_hz / cfg.kinect_hz))
        idx = set(range(0, n_samples, step)) | {n_samples - 1}
        for s, e in segments.values():
            idx |= {int(s), int(e)}
        return sorted(idx)

    def _frames(self, demo: Demo, hand: np.ndarray, poses: dict[str, np.ndarray],
                clouds: dict[str, dict[str, Any]]) -> DemoFrames:
        """The head Kinect's pictures of ``demo`` (at :meth:`kinect_indices`) and what
        perceiving and scoring them needs (see :class:`~skillprior.data.frames.DemoFrames`)."""
        scene = self.scene
        frames = []
        for t in self.kinect_indices(len(demo.time), demo.segments):
            joints = dict(zip(demo.joint_names, map(float, demo.joint_pos[t]), strict=True))
            scene.set_joint_positions({**DEFAULT_JOINTS, **joints})
            for slot, T in poses.items():
                scene.set_object_pose(slot, T[t])
            # the perception uses the depth (its points come from the noisy depth): no colour,
            # no points
            frames.append((t, scene.render(color=False, points_of=())))
        view = clouds["o1"]["view"]
        centres = {slot: T[:, :3, :3] @ self.models[slot].mesh.centroid + T[:, :3, 3]
                   for slot, T in poses.items()}
        return DemoFrames(
            frames=frames, model_view=("o1", view["frame"], view["pose"]), held="o1",
            hand=hand, true_poses=poses, centres=centres, object_ids=scene.object_ids,
            robot_ids=scene.robot_ids,
            part_samples={slot: self.part_samples(slot) for slot in poses},
            fused={s: (c["points"], c["normals"]) for s, c in clouds.items()})

    def part_samples(self, slot: str) -> tuple[np.ndarray, np.ndarray]:
        """(points (S, 3) object frame, part (S,) int): ``label_samples`` points sampled on the
        mesh of ``slot`` with their parts (once per object, seed 0)."""
        if slot not in self._part_samples:
            dense, _, part = self.models[slot].sample_points(self.config.label_samples,
                                                             np.random.default_rng(0))
            self._part_samples[slot] = (dense, part)
        return self._part_samples[slot]

    # -- the object models ---------------------------------------------------------------------

    def capture(self, layout: Layout, rng: np.random.Generator) -> dict[str, dict[str, Any]]:
        """Each object's cloud model (object frame) from the head Kinect, with part labels.

        Returns slot → {"points" (P, 3), "normals" (P, 3), "gt_part" (P,) int64, "view": the
        first view's {"frame": the rendered Frame, "pose": the object's (4, 4) pose then}}.
        """
        scene = self.scene
        torso = self.config.torso_lift
        torso = {} if torso is None else {"torso_lift_joint": torso}
        scene.set_joint_positions({**DEFAULT_JOINTS, **TUCKED_RIGHT_ARM, **torso})
        for slot in self.models:
            scene.set_object_pose(slot, _PARKED)
        where = {"o1": layout.capture, **layout.poses}
        out = {}
        for slot, model in self.models.items():
            T0 = where[slot]
            views = []
            first = None
            for flip, turn in CAPTURE_VIEWS:
                T = place_pose(model, T0[0, 3], T0[1, 3], _yaw(T0) + turn, self.task.table_z,
                               flip)
                scene.set_object_pose(slot, T)
                # the object's points (and the depth, for the perception's model view)
                frame = scene.render(color=False, points_of=[scene.object_ids[slot]])
                first = first or {"frame": frame, "pose": T}
                views.append(scene.object_view(slot, frame))
            scene.set_object_pose(slot, _PARKED)
            try:
                cloud = fuse_object_views(views, voxel=self.config.voxel)
            except ValueError as err:
                raise DemoError("capture", f"{slot}: {err}") from err
            label_rng = np.random.default_rng(rng.integers(2**63))
            dense, _, dense_part = model.sample_points(self.config.label_samples, label_rng)
            _, nearest = cKDTree(dense).query(cloud.points)
            labels = dense_part[nearest].astype(np.int64)
            seen = np.bincount(labels, minlength=model.n_parts)
            if np.any(seen == 0):
                missing = [model.part_names[i] for i in np.flatnonzero(seen == 0)]
                raise DemoError("capture", f"{slot} ({model.name}): parts {missing} unseen")
            normals = cloud.normals / np.linalg.norm(cloud.normals, axis=1, keepdims=True)
            out[slot] = {"points": cloud.points, "normals": normals, "gt_part": labels,
                         "view": first}
        return out

    # -- the arm -------------------------------------------------------------------------------

    def _ik_kwargs(self) -> dict[str, Any]:
        c = self.config
        return {"position_tol": c.position_tol, "orientation_tol": c.orientation_tol,
                "restarts": c.ik_restarts, "strict": True}

    def _initial_configuration(self, hand: np.ndarray) -> np.ndarray:
        kw = self._ik_kwargs()
        try:
            res = solve_ik(self.kin, torch.as_tensor(hand[None, :3, 3]),
                           torch.as_tensor(quat_wxyz(hand[None, :3, :3])),
                           q_init=self.q_ready, **kw)
        except IKError as err:
            raise DemoError("ik", f"start pose unreachable: {err}") from err
        return res.q[0].numpy()

    def _follow(self, path: np.ndarray, q_start: np.ndarray, chunk: int = 15) -> np.ndarray:
        """Joint values (N, 8) that put the tool frame on ``path`` (N, 4, 4): ``track_ik``
        from the previous solution, a chunk of samples at a time (so a path that leaves the
        workspace fails after one chunk), without random restarts (a restart would jump)."""
        kw = self._ik_kwargs() | {"restarts": 0}
        pos = torch.as_tensor(path[:, :3, 3])
        quat = torch.as_tensor(quat_wxyz(path[:, :3, :3]))
        out, prev = [], torch.as_tensor(q_start)
        for a in range(0, len(path), chunk):
            try:
                res = track_ik(self.kin, pos[a:a + chunk], quat[a:a + chunk], q_start=prev, **kw)
            except IKError as err:
                raise DemoError("ik", f"path step {a}+: {err}") from err
            out.append(res.q.numpy())
            prev = res.q[-1]
        q = np.concatenate(out)
        steps = np.abs(np.diff(np.concatenate([q_start[None], q]), axis=0))
        if steps.max() > self.config.max_joint_step:
            t, j = np.unravel_index(np.argmax(steps), steps.shape)
            raise DemoError("joint_jump", f"joint {self.kin.joint_names[j]} jumps by "
                                          f"{steps[t, j]:.3f} at step {t}")
        return q

    # -- checks --------------------------------------------------------------------------------

    def _check_objects(self, poses: dict[str, np.ndarray],
                       segments: dict[str, tuple[int, int]]) -> None:
        cfg = self.config
        boxes = {slot: self.geometry[slot].bounds_along(T) for slot, T in poses.items()}
        for slot, (lo, _) in boxes.items():
            depth = self.task.table_z - lo[:, 2].min()
            if depth > cfg.below_table_tol:
                raise DemoError("table", f"{slot} sinks {1000 * depth:.1f} mm into the table")
        slots = sorted(poses)
        for skill, (s, e) in segments.items():
            allowed = self.task.contacts.get(skill, frozenset())
            for i, a in enumerate(slots):
                for b in slots[i + 1:]:
                    if (a, b) in allowed or (b, a) in allowed:
                        continue
                    (lo_a, hi_a), (lo_b, hi_b) = boxes[a], boxes[b]
                    overlap = (np.minimum(hi_a[s:e + 1], hi_b[s:e + 1])
                               - np.maximum(lo_a[s:e + 1], lo_b[s:e + 1]))  # (n, 3)
                    hit = np.all(overlap > cfg.overlap_tol, axis=1)
                    if hit.any():
                        t = s + int(np.argmax(hit))
                        raise DemoError("collision", f"{a} and {b} overlap at step {t} ({skill})")

    # -- pictures ------------------------------------------------------------------------------

    def save_png(self, demo: Demo, index: int, path: str | Path, title: str | None = None
                 ) -> Path:
        """Render the demo's sample ``index`` (arm and objects) with the head Kinect to a PNG."""
        scene = self.scene
        joints = dict(zip(demo.joint_names, map(float, demo.joint_pos[index]), strict=True))
        scene.set_joint_positions({**DEFAULT_JOINTS, **joints})
        for slot, track in demo.objects.items():
            scene.set_object_pose(slot, track.pose[index])
        return scene.save_png(path, title=title)

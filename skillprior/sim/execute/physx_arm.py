"""The PR2's right arm driven through PhysX in a :class:`~skillprior.sim.world.scene.TableScene`.

>>> scene = TableScene(objects, dynamic=True)        # objects are rigid bodies
>>> run = PhysicsRunner(scene)                       # arm drives, 500 Hz physics, 100 Hz control
>>> run.reset(q0)                                    # (8,) torso + 7 right-arm joints
>>> run.grasp("o1")                                  # a drive holds o1 where it is in the hand
>>> run.follow(times, q_path, label="place")         # (N,), (N, 8): the arm tracks the path
>>> run.release(); run.settle(3.0)                   # o1 falls and comes to rest
>>> run.trace.poses["o1"][-1], run.contacts.of_kind("robot-table")

Rates (fixed by the DESIGN's measured costs, before any result): physics at
:attr:`PhysicsConfig.physics_hz` = 500 Hz (0.15–0.17 ms a step with the arm moving: 10 s of
motion ≈ 0.8 s of wall time; 2 ms steps keep 5 mm particles and 1 cm contacts stable),
control at 100 Hz (5 physics steps per control step): every control step sets each arm joint's
drive target and velocity target (feed-forward) from the joint path, and records the state.

Arm: the 8 joints :data:`ARM_JOINTS` (the order of :func:`skillprior.sim.teach.demonstrator.
arm_kinematics`) get PD drives K = 1e4, D = 1e3 with the URDF's effort limits as force limits
(the DESIGN measured 1.2 mm tool lag with the velocity feed-forward); the other joints keep the
scene's stiff drives. Robot links have gravity off and no self-collision (the scene's choice).

Grasp: :meth:`PhysicsRunner.grasp` creates a drive between ``r_gripper_tool_frame`` and the
object at their current relative pose: x, y, z limits (0, 0) lock the translation, a slerp drive
(K = 1e4, D = 1e2) holds the rotation (the DESIGN: twist/cone limits do not lock it). This is a
ManiSkill-style grasp constraint; the gripper's fingers are not closed physically: the held
object's shapes stop colliding with the robot's links (collision groups) from the grasp on,
because the demos' grasp poses put the fingers inside the object's hull. After
:meth:`~PhysicsRunner.release` the object keeps ignoring the robot (the hand that just let go
still overlaps it) and collides with everything else.

Particles: :meth:`PhysicsRunner.spawn_spheres` puts N spheres (default r = 5 mm, or a given
radius and contact offset) on a grid inside a box; :func:`revolved_shell` makes a hollow
collision shell of a revolved container (a bottle's catalogue hulls are solid; the wall
:func:`shell_profile` is its thickness normal to the profile) so that they can be held in it;
:func:`narrowest_passage` is the opening they leave it through (sizing the grains:
:mod:`skillprior.sim.execute.physx_world`).
"""

from __future__ import annotations

import itertools
import math
import time
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import trimesh

from skillprior.sim.world.contacts import ContactLog
from skillprior.sim.world.scene import (
    ROBOT_GROUP,
    ROBOT_IGNORE_BIT,
    TableScene,
    pose_matrix,
    sapien_pose,
)

ARM_JOINTS = (
    "torso_lift_joint",
    "r_shoulder_pan_joint",
    "r_shoulder_lift_joint",
    "r_upper_arm_roll_joint",
    "r_elbow_flex_joint",
    "r_forearm_roll_joint",
    "r_wrist_flex_joint",
    "r_wrist_roll_joint",
)
"""The joints a joint path drives, in its column order (torso lift + 7 right-arm joints)."""
TOOL_LINK = "r_gripper_tool_frame"
_PASS_THROUGH_BIT = 1 << 29  # with the robot's group word: pairs sharing it do not collide
# Collision words 0/1 (a pair collides if one's word 0 meets the other's word 1): the robot's
# links are kind 4 and accept kind 1 (everything else), particles are kind 2 and accept kinds
# 1 and 2, so particles collide with each other and every object but not with the robot.
_ROBOT_KIND, _PARTICLE_KIND, _DEFAULT_KIND = 4, 2, 1


@dataclass(frozen=True)
class PhysicsConfig:
    """Rates (Hz), drive gains, grasp drive, contact threshold and particles (SI units).

    ``sphere_density`` 1000 kg/m³ (water: a 5 mm sphere weighs 0.52 g). ``sleep_speed``: a body
    slower than this (m/s, and 20 × it in rad/s) counts as at rest for
    :meth:`PhysicsRunner.settle` even if PhysX has not put it to sleep yet.
    """

    physics_hz: float = 500.0
    control_hz: float = 100.0
    stiffness: float = 1e4
    damping: float = 1e3
    grasp_stiffness: float = 1e4
    grasp_damping: float = 1e2
    contact_impulse: float = 1e-5
    sphere_radius: float = 0.005
    sphere_density: float = 1000.0
    sphere_friction: tuple[float, float] = (0.0, 0.0)
    sleep_speed: float = 2e-3

    def __post_init__(self) -> None:
        ratio = self.physics_hz / self.control_hz
        if not (self.control_hz > 0 and ratio >= 1 and abs(ratio - round(ratio)) < 1e-9):
            raise ValueError(f"physics_hz / control_hz must be a whole number >= 1, got "
                             f"{self.physics_hz} / {self.control_hz}")

    @property
    def substeps(self) -> int:
        return round(self.physics_hz / self.control_hz)

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return 1.0 / self.control_hz


@lru_cache(maxsize=1)
def urdf_efforts() -> dict[str, float]:
    """Joint name → the URDF's effort limit (N or N·m) of the cleaned PR2 URDF."""
    from skillprior.robot.urdf import pr2_urdf_path

    out = {}
    for joint in ET.parse(pr2_urdf_path()).getroot().iter("joint"):
        limit = joint.find("limit")
        if limit is not None and limit.get("effort") is not None:
            out[joint.get("name")] = float(limit.get("effort"))
    return out


@dataclass
class Trace:
    """What a run did, one row per control step (and one for the state it started from).

    ``t`` (N,) s; ``q_target`` / ``q`` (N, 8) the drives' targets and the measured joints
    (:data:`ARM_JOINTS`); ``tool`` (N, 4, 4) ``T_base_tool``; ``poses`` name → (N, 4, 4) every
    object's pose; ``segments`` label → (first, last) row of each :meth:`PhysicsRunner.follow`
    or :meth:`~PhysicsRunner.settle`; ``touching`` the (kind, a, b) pairs of
    :class:`~skillprior.sim.world.contacts.ContactEvent` in contact at each row; ``spheres`` (n, 3)
    the particles' centres at each row; ``physics_steps``; ``wall_s`` spent stepping and
    recording, ``step_wall_s`` of it in PhysX's own steps.
    """

    t: list[float] = field(default_factory=list)
    q_target: list[np.ndarray] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    tool: list[np.ndarray] = field(default_factory=list)
    poses: dict[str, list[np.ndarray]] = field(default_factory=dict)
    segments: dict[str, tuple[int, int]] = field(default_factory=dict)
    touching: list[frozenset] = field(default_factory=list)
    spheres: list[np.ndarray] = field(default_factory=list)
    physics_steps: int = 0
    wall_s: float = 0.0
    step_wall_s: float = 0.0

    def __len__(self) -> int:
        return len(self.t)

    def arrays(self) -> dict[str, np.ndarray]:
        """The rows as arrays: ``t``, ``q_target``, ``q``, ``tool`` and ``pose/<name>``."""
        out = {"t": np.asarray(self.t), "q_target": np.asarray(self.q_target),
               "q": np.asarray(self.q), "tool": np.asarray(self.tool)}
        out.update({f"pose/{k}": np.asarray(v) for k, v in self.poses.items()})
        return out

    def pose_array(self, name: str, segment: str | None = None) -> np.ndarray:
        """(n, 4, 4) the poses of ``name`` (over ``segment``'s rows, both ends included)."""
        P = np.asarray(self.poses[name])
        if segment is None:
            return P
        s, e = self.segments[segment]
        return P[s:e + 1]


class PhysicsRunner:
    """Drives the PR2's right arm through PhysX and records what happens (module docstring).

    ``scene``: a :class:`TableScene` built with ``dynamic=True``; its timestep is set to
    ``1 / config.physics_hz``.
    """

    def __init__(self, scene: TableScene, config: PhysicsConfig | None = None) -> None:
        import sapien

        if not scene.dynamic:
            raise ValueError("PhysicsRunner needs a TableScene(dynamic=True): its objects are "
                             "kinematic")
        self.scene = scene
        self.config = c = config or PhysicsConfig()
        scene.scene.set_timestep(1.0 / c.physics_hz)
        scene.timestep = 1.0 / c.physics_hz
        joints = {j.name: j for j in scene.robot.get_active_joints()}
        efforts = urdf_efforts()
        self._arm = [joints[n] for n in ARM_JOINTS]
        self._arm_index = [scene.joint_names.index(n) for n in ARM_JOINTS]
        for j in self._arm:
            j.set_drive_properties(c.stiffness, c.damping, efforts[j.name], "force")
        for link in scene.robot.get_links():
            for shape in link.collision_shapes:
                g = shape.get_collision_groups()
                shape.set_collision_groups([_ROBOT_KIND, _DEFAULT_KIND, g[2], g[3]])
        self._tool = scene._links[TOOL_LINK]
        self._sapien = sapien
        self.contacts = ContactLog(c.contact_impulse)
        self.trace = Trace(poses={n: [] for n in scene.object_names})
        self.held: str | None = None
        self._drive = None
        self.spheres: list = []
        self.time = 0.0
        self._q_target = self.q()

    # -- state ---------------------------------------------------------------------------------

    def q(self) -> np.ndarray:
        """(8,) the arm joints' measured positions."""
        return np.asarray(self.scene.robot.get_qpos(), dtype=np.float64)[self._arm_index]

    def tool_pose(self) -> np.ndarray:
        """(4, 4) ``T_base_tool`` now."""
        return pose_matrix(self._tool.entity_pose)

    def object_pose(self, name: str) -> np.ndarray:
        return self.scene.object_pose(name)

    def _body(self, name: str):
        try:
            return self.scene._objects[name].body
        except KeyError:
            raise KeyError(f"no object {name!r}; objects: {self.scene.object_names}") from None

    def reset(self, q: Sequence[float], record: bool = True) -> None:
        """Put the arm at ``q`` (8,) and every other joint at its drive's target, at rest
        (kinematically; the drives then hold them there)."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (len(ARM_JOINTS),):
            raise ValueError(f"q: expected shape ({len(ARM_JOINTS)},), got {q.shape}")
        # every other joint back where the scene was built (and its drive's target with it): a
        # finger pressed open by an earlier run would otherwise start deflected and fight the
        # wrist's force-limited drive, and the drives' targets are no rest to go back to, since
        # every kinematic posing (a strip's frames: TableScene.set_joint_positions) sets them to
        # the pose drawn; runs after a drawn one then started with the fingers 1e-5 to 1e-4 rad
        # off and followed the same joint path up to 0.2 rad apart (the wipe failures)
        held = {n: v for n, v in self.scene.initial_joints.items() if n not in ARM_JOINTS}
        self.scene.set_joint_positions({**held, **dict(zip(ARM_JOINTS, map(float, q),
                                                           strict=True))})
        for j in self._arm:
            j.set_drive_velocity_target(0.0)
        self._q_target = self.q()
        if record:
            self._record()

    def _record(self, touching: frozenset = frozenset()) -> None:
        tr = self.trace
        tr.touching.append(touching)
        tr.spheres.append(self.sphere_positions())
        tr.t.append(self.time)
        tr.q_target.append(np.array(self._q_target))
        tr.q.append(self.q())
        tr.tool.append(self.tool_pose())
        for name in tr.poses:
            tr.poses[name].append(self.object_pose(name))

    # -- stepping ------------------------------------------------------------------------------

    def _control_step(self, q_target: np.ndarray, dq_target: np.ndarray) -> None:
        for j, q, dq in zip(self._arm, q_target, dq_target, strict=True):
            j.set_drive_target(float(q))
            j.set_drive_velocity_target(float(dq))
        self._q_target = np.array(q_target, dtype=np.float64)
        tic = time.perf_counter()
        for _ in range(self.config.substeps):
            self.scene.scene.step()
        self.trace.step_wall_s += time.perf_counter() - tic
        self.trace.physics_steps += self.config.substeps
        self.time += self.config.dt
        now = self.contacts.record(self.scene.scene.get_contacts(), self.time)
        self._record(frozenset((e.kind, e.a, e.b) for e in now))
        self.trace.wall_s += time.perf_counter() - tic

    def follow(self, times: Sequence[float], q_path: np.ndarray, label: str | None = None
               ) -> tuple[int, int]:
        """Track the joint path ``q_path`` (N, 8) given at ``times`` (N,) s (increasing; shifted
        to start now) at the control rate: targets and feed-forward velocities from a clamped
        cubic spline (zero velocity at both ends). Returns the rows (first, last) of the trace
        it wrote (first = the row before it started), also stored under ``label``."""
        from scipy.interpolate import CubicSpline

        t = np.asarray(times, dtype=np.float64)
        q_path = np.asarray(q_path, dtype=np.float64)
        if q_path.ndim != 2 or q_path.shape[1] != len(ARM_JOINTS) or len(t) != len(q_path):
            raise ValueError(f"q_path: expected (N, {len(ARM_JOINTS)}) with N = len(times) = "
                             f"{len(t)}, got {q_path.shape}")
        if not np.all(np.isfinite(q_path)):
            raise ValueError("q_path holds non-finite values")
        first = len(self.trace) - 1
        if len(t) >= 2:
            if np.any(np.diff(t) <= 0):
                raise ValueError("times must increase")
            spline = CubicSpline(t - t[0], q_path, bc_type="clamped")
            n = max(1, math.ceil((t[-1] - t[0]) * self.config.control_hz - 1e-9))
            grid = np.minimum(np.arange(1, n + 1) * self.config.dt, t[-1] - t[0])
            Q, dQ = spline(grid), spline(grid, 1)
            for q, dq in zip(Q, dQ, strict=True):
                self._control_step(q, dq)
        span = (first, len(self.trace) - 1)
        if label is not None:
            self.trace.segments[label] = span
        return span

    def hold(self, seconds: float, label: str | None = None) -> tuple[int, int]:
        """Keep the arm at its last target for ``seconds`` (control steps, recorded)."""
        first = len(self.trace) - 1
        for _ in range(max(0, round(seconds * self.config.control_hz))):
            self._control_step(self._q_target, np.zeros(len(ARM_JOINTS)))
        span = (first, len(self.trace) - 1)
        if label is not None:
            self.trace.segments[label] = span
        return span

    def _bodies(self) -> list:
        out = [o.body for o in self.scene._objects.values()]
        return out + [s.find_component_by_type(self._sapien.physx.PhysxRigidDynamicComponent)
                      for s in self.spheres]

    def at_rest(self) -> bool:
        """Every object and sphere asleep or slower than ``config.sleep_speed``."""
        v = self.config.sleep_speed
        for b in self._bodies():
            if b.is_sleeping:
                continue
            if (np.linalg.norm(b.linear_velocity) > v
                    or np.linalg.norm(b.angular_velocity) > 20 * v):
                return False
        return True

    def settle(self, max_s: float = 3.0, min_s: float = 0.2, label: str | None = "settle"
               ) -> float:
        """Hold the arm and step until every body is at rest (after at least ``min_s``) or
        ``max_s`` has passed; returns the seconds simulated."""
        first, t0 = len(self.trace) - 1, self.time
        while self.time - t0 < max_s - 1e-9:
            self._control_step(self._q_target, np.zeros(len(ARM_JOINTS)))
            if self.time - t0 >= min_s and self.at_rest():
                break
        if label is not None:
            self.trace.segments[label] = (first, len(self.trace) - 1)
        return self.time - t0

    # -- grasping ------------------------------------------------------------------------------

    def _ignore_robot(self, name: str) -> None:
        for shape in self._body(name).collision_shapes:
            g = shape.get_collision_groups()
            shape.set_collision_groups([g[0], g[1], g[2] | ROBOT_IGNORE_BIT, ROBOT_GROUP])

    def pass_through(self, a: str, b: str) -> None:
        """Objects ``a`` and ``b`` stop colliding with each other (a knife's blade through a
        banana: rigid bodies cannot be cut); each still collides with everything else."""
        for name in (a, b):
            for shape in self._body(name).collision_shapes:
                g = shape.get_collision_groups()
                shape.set_collision_groups([g[0], g[1], g[2] | _PASS_THROUGH_BIT, ROBOT_GROUP])

    def set_contact_offset(self, name: str, offset: float) -> None:
        """Set the contact offset (m) of every collision shape of object ``name``. PhysX makes
        contact points for a shape pair within the sum of their offsets (the scene's default:
        1 cm each): a small offset on a many-hull shell keeps a particle inside it from pairing
        with every hull around it; it must still exceed what a body moves in one physics step
        (speculative contacts), or fast bodies pass through thin walls."""
        if not offset > 0:
            raise ValueError(f"contact offset must be > 0 m, got {offset}")
        for shape in self._body(name).collision_shapes:
            shape.set_contact_offset(float(offset))

    def grasp(self, name: str) -> None:
        """Hold object ``name`` where it is relative to the tool frame (module docstring)."""
        if self.held is not None:
            raise RuntimeError(f"already holding {self.held!r}: release it first")
        sapien, c = self._sapien, self.config
        body = self._body(name)
        self._ignore_robot(name)
        rel = np.linalg.inv(self.tool_pose()) @ self.object_pose(name)
        drive = self.scene.scene.create_drive(self._tool, sapien_pose(rel), body,
                                              sapien.Pose())
        drive.set_limit_x(0, 0)
        drive.set_limit_y(0, 0)
        drive.set_limit_z(0, 0)
        drive.set_drive_property_slerp(c.grasp_stiffness, c.grasp_damping)
        self._drive, self.held = drive, name

    def release(self) -> str | None:
        """Let go of the held object (it then falls under gravity); returns its name."""
        if self.held is None:
            return None
        body = self._body(self.held)
        body.entity.remove_component(self._drive)
        body.wake_up()
        name, self.held, self._drive = self.held, None, None
        return name

    # -- particles -----------------------------------------------------------------------------

    def spawn_spheres(self, n: int, low: Sequence[float], high: Sequence[float],
                      frame: np.ndarray | None = None, ignore_robot: bool = True,
                      radius: float | None = None, contact_offset: float | None = None
                      ) -> np.ndarray:
        """``n`` spheres on a grid inside the box [low, high] (3,) given in ``frame`` (4, 4;
        default: base), at least one radius from its faces; (n, 3) their base positions.
        ``ignore_robot``: the spheres pass through the robot's links (the demos' grasps put the
        closed fingers inside the held container, where the particles are); they still collide
        with each other and every object (collision words 0 and 1, see ``_ROBOT_KIND``).
        ``radius``: m (default ``config.sphere_radius``); ``contact_offset``: m, the spheres'
        shapes' contact offset (default: the scene's, 1 cm; see :meth:`set_contact_offset`).

        ValueError if the box cannot hold ``n`` spheres 2 r + 1 mm apart."""
        sapien, c = self._sapien, self.config
        r = c.sphere_radius if radius is None else float(radius)
        if not r > 0:
            raise ValueError(f"sphere radius must be > 0 m, got {r}")
        lo, hi = np.asarray(low, float) + r, np.asarray(high, float) - r
        pitch = 2 * r + 0.001
        counts = np.floor(np.maximum(hi - lo, 0) / pitch).astype(int) + 1
        counts[hi < lo] = 0
        if int(np.prod(counts)) < n:
            raise ValueError(f"a box of {np.round(hi - lo + 2 * r, 4).tolist()} m holds "
                             f"{int(np.prod(counts))} spheres of r = {r} m, not {n}")
        axes = [lo[i] + pitch * np.arange(counts[i]) for i in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        grid = grid[np.lexsort((grid[:, 1], grid[:, 0], grid[:, 2]))][:n]  # bottom layers first
        T = np.eye(4) if frame is None else pose_matrix(frame)
        world = grid @ T[:3, :3].T + T[:3, 3]
        material = sapien.physx.PhysxMaterial(*c.sphere_friction, 0.0)
        for p in world:
            builder = self.scene.scene.create_actor_builder()
            builder.add_sphere_collision(radius=r, material=material, density=c.sphere_density)
            builder.add_sphere_visual(radius=r, material=sapien.render.RenderMaterial(
                base_color=[0.15, 0.45, 0.95, 1.0]))
            builder.set_initial_pose(sapien.Pose(p.astype(np.float32)))
            sphere = builder.build(name=f"sphere_{len(self.spheres)}")
            for shape in sphere.find_component_by_type(
                    sapien.physx.PhysxRigidDynamicComponent).collision_shapes:
                if ignore_robot:
                    g = shape.get_collision_groups()
                    shape.set_collision_groups([_PARTICLE_KIND, _DEFAULT_KIND | _PARTICLE_KIND,
                                                g[2], g[3]])
                if contact_offset is not None:
                    shape.set_contact_offset(float(contact_offset))
            # PhysX's default sleep threshold (5e-3 m²/s² of kinetic energy per mass: 10 cm/s)
            # froze grains on a tilting bottle's wall; a particle sleeps only below the speed
            # :meth:`at_rest` calls at rest
            sphere.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent
                                          ).set_sleep_threshold(0.5 * c.sleep_speed ** 2)
            self.spheres.append(sphere)
        return world

    def clear_spheres(self) -> None:
        """Remove every particle from the scene."""
        for sphere in self.spheres:
            self.scene.scene.remove_entity(sphere)
        self.spheres = []

    def sphere_positions(self) -> np.ndarray:
        """(n, 3) the spheres' centres in base."""
        return np.array([np.asarray(s.pose.p, dtype=np.float64) for s in self.spheres]
                        ).reshape(-1, 3)


def count_spheres(points: np.ndarray, inside: np.ndarray, table_z: float, radius: float
                  ) -> dict[str, int]:
    """Where particles ended: ``inside`` (n,) bool marks those in the target region; the rest
    are ``on_table`` (resting on the table top: centre within 2 r of it), ``below_table``
    (fell off: centre under the table top) or ``elsewhere`` (e.g. still in the container)."""
    z = np.asarray(points)[:, 2]
    inside = np.asarray(inside, dtype=bool)
    on = ~inside & (z >= table_z) & (z <= table_z + 2 * radius)
    below = ~inside & (z < table_z)
    return {"inside": int(inside.sum()), "on_table": int(on.sum()),
            "below_table": int(below.sum()),
            "elsewhere": int(len(z) - inside.sum() - on.sum() - below.sum())}


def in_cylinder(points: np.ndarray, T: np.ndarray, radius: float, z_low: float, z_high: float
                ) -> np.ndarray:
    """(n,) bool: points within ``radius`` of the z axis of frame ``T`` (4, 4) and between
    ``z_low`` and ``z_high`` along it (e.g. a bowl's opening in the bowl's frame)."""
    T = pose_matrix(T)
    local = (np.asarray(points) - T[:3, 3]) @ T[:3, :3]
    return (np.hypot(local[:, 0], local[:, 1]) <= radius) & (local[:, 2] >= z_low) & (
        local[:, 2] <= z_high)


def shell_profile(mesh: trimesh.Trimesh, thickness: float = 0.003, min_radius: float = 0.004
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The wall of a hollow shell of a container revolved about its z axis (a bottle).

    The outer radius profile r(z) is read from the mesh (the largest distance from the axis of
    the vertices at each height; heights where r < ``min_radius``, the top cap's centre, are
    dropped). Each band between consecutive heights is a wall ``thickness`` thick measured
    *normal to the band*: its inner edge is the outer one moved by ``thickness`` along the
    band's inward normal (a radial 3 mm on a shoulder sloping at 15° would leave 0.8 mm of wall
    for a particle to be pushed through). Returns ``heights`` (K,), ``outer`` (K,) radii and
    ``inner`` (K - 1, 2, 2): each band's inner edge, (radius, z) at its lower and upper ring."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    z = np.round(v[:, 2], 5)
    r = np.hypot(v[:, 0], v[:, 1])
    heights = np.unique(z)
    radius = np.array([r[z == h].max() for h in heights])
    keep = radius >= min_radius
    heights, radius = heights[keep], radius[keep]
    if len(heights) < 2:
        raise ValueError(f"{mesh}: fewer than two rings with radius >= {min_radius} m")
    dr, dz = np.diff(radius), np.diff(heights)
    length = np.maximum(np.hypot(dr, dz), 1e-12)
    nr, nz = -dz / length, dr / length  # the inward normal of a band going up the profile
    inner = np.empty((len(dr), 2, 2))
    for end, (rr, zz) in enumerate(((radius[:-1], heights[:-1]), (radius[1:], heights[1:]))):
        inner[:, end, 0] = np.maximum(rr + thickness * nr, 0.5 * rr)
        inner[:, end, 1] = zz + thickness * nz
    return heights, radius, inner


def narrowest_passage(mesh: trimesh.Trimesh, thickness: float = 0.003, sectors: int = 16
                      ) -> float:
    """m, the diameter of the narrowest opening a particle leaving :func:`revolved_shell`'s
    shell passes, from its widest ring up to the mouth (for a bottle: the mouth's inner
    diameter): the smallest inner radius above the widest ring, at the flat of a sector's
    chord (× cos(π / sectors)), doubled."""
    _, outer, inner = shell_profile(mesh, thickness)
    widest = min(int(np.argmax(outer)), len(inner) - 1)
    return 2.0 * float(inner[widest:, :, 0].min()) * math.cos(math.pi / sectors)


def revolved_shell(mesh: trimesh.Trimesh, thickness: float = 0.003, sectors: int = 16,
                   min_radius: float = 0.004) -> list[trimesh.Trimesh]:
    """Convex pieces of a hollow shell of a container revolved about its z axis (a bottle).

    The wall is :func:`shell_profile`'s (``thickness`` normal to each band); each band × each
    of ``sectors`` angular sectors becomes one convex piece; a floor disc ``thickness`` thick
    closes the bottom; the top (the mouth) stays open. Object frame, (hulls) as
    ``SceneObject.collision`` takes them.
    """
    heights, radius, inner = shell_profile(mesh, thickness, min_radius)
    pieces = []
    th = np.linspace(0, 2 * np.pi, sectors + 1)
    for i in range(len(heights) - 1):
        z0, z1, r0, r1 = heights[i], heights[i + 1], radius[i], radius[i + 1]
        if z1 - z0 < 1e-4:
            continue
        for a, b in itertools.pairwise(th):
            angles = np.array([a, (a + b) / 2, b])
            pts = []
            for (rad, zz) in ((r0, z0), (r1, z1), *inner[i]):
                pts += [(rad * np.cos(t), rad * np.sin(t), zz) for t in angles]
            pieces.append(trimesh.convex.convex_hull(np.array(pts)))
    base = [(radius[0] * np.cos(t), radius[0] * np.sin(t), zz)
            for t in th[:-1] for zz in (heights[0], heights[0] + thickness)]
    pieces.append(trimesh.convex.convex_hull(np.array(base)))
    return pieces


def object_trace_summary(trace: Trace, names: Mapping[str, str] | None = None) -> dict:
    """JSON-ready summary of a trace: rows, physics steps, wall time, each object's net
    displacement (m) from the first row to the last."""
    out = {"rows": len(trace), "physics_steps": trace.physics_steps,
           "wall_s": round(trace.wall_s, 4), "displacement": {}}
    for name, P in trace.poses.items():
        if P:
            d = np.asarray(P[-1])[:3, 3] - np.asarray(P[0])[:3, 3]
            out["displacement"][(names or {}).get(name, name)] = [round(float(x), 5) for x in d]
    return out

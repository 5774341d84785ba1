"""A task's skills executed in PhysX and judged on the simulated states.

:class:`PhysicalWorld` holds one :class:`~skillprior.sim.world.scene.TableScene` (``dynamic=True``)
with a task's objects as rigid bodies: the models' convex hulls and masses
(:attr:`ObjectModel.collision`, ``mass``), one friction pair :data:`FRICTION` for the table and
every object that does not bring its own (:attr:`ObjectModel.friction`: a user's mesh with
``friction=``; every catalogue object keeps :data:`FRICTION`), and a hollow shell
(:func:`~skillprior.sim.execute.physx_arm.revolved_shell`) for a held container whose catalogue
hulls are solid (the pour's bottle, :attr:`Task.hollow`).

- :meth:`PhysicalWorld.start` puts a fresh PhysX scene (after the first start: a new
  :class:`~skillprior.sim.world.scene.TableScene`; a scene that has run carries state no pose reset
  clears, so the same ground-truth pour put 23, 21 and 25 of 30 spheres in the bowl on three
  runs in one scene) in a state (arm joints, every object's pose), holds
  ``o1`` by a grasp drive where it is in the hand, lets the task's pairs pass through each other
  (:attr:`Task.pass_through`: a knife through a banana, which rigid bodies cannot cut) and fills
  ``o1`` with :attr:`Task.particles` spheres (held still :data:`PARTICLE_REST_S` s to rest;
  the particles' and the shell's shapes get :func:`particle_contact_offset`).
- :meth:`PhysicalWorld.simulate` drives the arm along a skill's joint path (the executor's IK of
  the skill's hand path, at its sample rate; the runner resamples to the control rate) and
  returns the skill's :class:`PhysicalRun`: the *measured* joints, tool poses, object poses, the
  contacts of each control step and the particles' positions.
- :meth:`PhysicalWorld.finish` ends a task: lets go of ``o1`` if :attr:`Task.release_at_end`
  (placing, tilting) and settles (until every body is at rest, at most ``settle_s``).
- :func:`contact_failures` turns a run's contacts into failures: any arm link touching the
  table, the floor or an object that is not the skill's target, two objects touching that the
  task does not allow (:attr:`Task.contacts`), or an object knocked off the table (touching the
  floor, or ending below the table top).
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skillprior.sim.execute.physx_arm import (
    ARM_JOINTS,
    PhysicsConfig,
    PhysicsRunner,
    revolved_shell,
)
from skillprior.sim.world.object_model import ObjectModel
from skillprior.sim.world.scene import SceneObject, TableScene, TableSpec

FRICTION = (0.6, 0.5)
"""(static, dynamic) friction of every object and the table: wood / cardboard / plastic on wood
are 0.3–0.6 dynamic; one pair for all keeps the choice out of the results."""
PARTICLE_REST_S = 0.3
"""s the held container is kept still after the particles are spawned, for them to land."""
OFF_TABLE = 0.02
"""m: an object whose frame (its bottom) ends this far below the table top fell off it."""
SHELL_THICKNESS = 0.003
"""m, the wall of a hollow shell (:func:`revolved_shell`), normal to the wall."""
MAX_FALL = 0.3
"""m, the highest a particle falls in a task (a bottle's mouth over the table is < 30 cm)."""
_SLOT_RGBA = {"o1": (0.85, 0.35, 0.25, 1.0), "o2": (0.25, 0.55, 0.85, 1.0),
              "o3": (0.45, 0.70, 0.35, 1.0)}


@dataclass
class PhysicalRun:
    """A skill as PhysX played it, one row per control step (row 0: the state it started from).

    ``q`` (N, 8), ``hand`` (N, 4, 4), ``poses`` slot → (N, 4, 4), ``touching`` per row the
    (kind, a, b) pairs in contact, ``spheres`` per row (n, 3), ``physics_steps``, ``t`` (N,) s.
    """

    q: np.ndarray
    hand: np.ndarray
    poses: dict[str, np.ndarray]
    touching: list[frozenset]
    spheres: list[np.ndarray]
    t: np.ndarray
    physics_steps: int
    events: list[dict] = field(default_factory=list)

    def extend(self, other: PhysicalRun) -> PhysicalRun:
        """This run followed by ``other`` (whose row 0 is this run's last row)."""
        return PhysicalRun(
            np.concatenate([self.q, other.q[1:]]), np.concatenate([self.hand, other.hand[1:]]),
            {s: np.concatenate([P, other.poses[s][1:]]) for s, P in self.poses.items()},
            self.touching + other.touching[1:], self.spheres + other.spheres[1:],
            np.concatenate([self.t, other.t[1:]]), self.physics_steps + other.physics_steps,
            _merge_events(self.events, other.events))


def _merge_events(a: list[dict], b: list[dict]) -> list[dict]:
    out = {(e["kind"], e["a"], e["b"]): dict(e) for e in a}
    for e in b:
        key = (e["kind"], e["a"], e["b"])
        if key in out:
            o = out[key]
            o["first_t"] = min(o["first_t"], e["first_t"])
            o["last_t"] = max(o["last_t"], e["last_t"])
            o["steps"] += e["steps"]
            o["max_impulse"] = max(o["max_impulse"], e["max_impulse"])
            o["min_separation"] = min(o["min_separation"], e["min_separation"])
        else:
            out[key] = dict(e)
    return sorted(out.values(), key=lambda e: e["first_t"])


def particle_contact_offset(config: PhysicsConfig) -> float:
    """m, the contact offset of the particles' and the hollow shell's shapes: half of what a
    particle that fell :data:`MAX_FALL` moves in one physics step, so that a pair's summed
    offset (particle–particle, particle–shell) covers one step's travel (PhysX's speculative
    contacts: no tunnelling through the 3 mm wall) — 2.4 mm at 500 Hz, where the scene's
    default 1 cm per shape paired every particle in a 2 cm neck with every hull around it."""
    return 0.5 * math.sqrt(2.0 * 9.81 * MAX_FALL) / float(config.physics_hz)


def collision_hulls(task, slot: str, model: ObjectModel) -> list:
    """The convex hulls ``slot``'s object collides with: a hollow shell for a slot the task
    lists in :attr:`Task.hollow`, else the catalogue's hulls."""
    if slot in getattr(task, "hollow", ()):
        return revolved_shell(model.mesh, SHELL_THICKNESS)
    return list(model.collision)


class PhysicalWorld:
    """One task's objects as rigid bodies in PhysX with the PR2 (see the module docstring).

    ``models``: slot → :class:`ObjectModel`; ``settle_s``: the longest settle after a task.
    ``scene``: the current :class:`~skillprior.sim.world.scene.TableScene`, replaced by every
    :meth:`start` after the first (hold the world, not its scene, across starts).
    """

    def __init__(self, task, models: Mapping[str, ObjectModel], config: PhysicsConfig | None
                 = None, table: TableSpec | None = None, settle_s: float = 5.0) -> None:
        self.task = task
        self.models = dict(models)
        self.config = config or PhysicsConfig()
        self.settle_s = float(settle_s)
        parked = [np.array([[1, 0, 0, 5.0 + 2 * i], [0, 1, 0, 0], [0, 0, 1, 0.5], [0, 0, 0, 1]])
                  for i in range(len(self.models))]
        self._objects = [SceneObject(slot, m.mesh, T, rgba=_SLOT_RGBA.get(slot, (0.6, 0.6, 0.6, 1)),
                                     collision=collision_hulls(task, slot, m), mass=m.mass,
                                     friction=m.friction)
                         for (slot, m), T in zip(self.models.items(), parked, strict=True)]
        self._table = table
        self.scene = self._new_scene()
        self.runner: PhysicsRunner | None = None
        self.physics_steps = 0

    def _new_scene(self) -> TableScene:
        return TableScene(self._objects, table=self._table, dynamic=True, friction=FRICTION)

    def start(self, q: np.ndarray, poses: Mapping[str, np.ndarray]) -> PhysicalRun | None:
        """Put the arm at ``q`` (8,) and every object at ``poses`` (slot → (4, 4)) at rest, hold
        ``o1`` where it is, and fill it with particles (if the task pours); the particles' rest
        as a run (None without particles)."""
        if self.runner is not None:  # a PhysX scene that has run carries state: a new one
            self.scene = self._new_scene()
        for slot, T in poses.items():
            self.scene.set_object_pose(slot, T)
        self.runner = run = PhysicsRunner(self.scene, self.config)
        run.reset(q)
        run.grasp("o1")
        for a, b in getattr(self.task, "pass_through", ()):
            run.pass_through(a, b)
        n = int(getattr(self.task, "particles", 0))
        if not n:
            return None
        m = self.models["o1"]
        offset = particle_contact_offset(self.config)
        if "o1" in getattr(self.task, "hollow", ()):
            run.set_contact_offset("o1", offset)
        r_in = 0.5 * float(min(m.extents[:2])) - SHELL_THICKNESS - 0.001
        half = r_in / np.sqrt(2.0)
        z0 = float(m.mesh.vertices[:, 2].min()) + SHELL_THICKNESS + 0.001
        run.spawn_spheres(n, (-half, -half, z0), (half, half, z0 + 0.6 * float(m.extents[2])),
                          frame=run.object_pose("o1"), contact_offset=offset)
        return self._run_of(run.hold(PARTICLE_REST_S))

    def state(self) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """(q (8,), T_base_tool, slot → pose) now."""
        run = self._runner()
        return run.q(), run.tool_pose(), {s: run.object_pose(s) for s in self.models}

    def _runner(self) -> PhysicsRunner:
        if self.runner is None:
            raise RuntimeError("PhysicalWorld: call start() first")
        return self.runner

    def _run_of(self, rows: tuple[int, int]) -> PhysicalRun:
        run, (s, e) = self._runner(), rows
        tr = run.trace
        t_lo, t_hi = tr.t[s], tr.t[e]
        events = [ev.as_dict() for ev in run.contacts.events.values()
                  if ev.last_t >= t_lo and ev.first_t <= t_hi]
        steps = (e - s) * run.config.substeps
        self.physics_steps += steps
        return PhysicalRun(np.asarray(tr.q[s:e + 1]), np.asarray(tr.tool[s:e + 1]),
                           {k: np.asarray(v[s:e + 1]) for k, v in tr.poses.items()},
                           list(tr.touching[s:e + 1]), list(tr.spheres[s:e + 1]),
                           np.asarray(tr.t[s:e + 1]), steps, events)

    def simulate(self, q_path: np.ndarray, rate_hz: float, label: str | None = None
                 ) -> PhysicalRun:
        """Drive the arm along ``q_path`` (N, 8; row 0 = where it is) sampled at ``rate_hz``."""
        q_path = np.asarray(q_path, dtype=np.float64)
        times = np.arange(len(q_path)) / float(rate_hz)
        return self._run_of(self._runner().follow(times, q_path, label=label))

    def finish(self) -> PhysicalRun:
        """End the task: let go of o1 if the task releases it, settle; the settling as a run."""
        run = self._runner()
        first = len(run.trace) - 1
        if getattr(self.task, "release_at_end", False):
            run.release()
        run.settle(self.settle_s)
        return self._run_of((first, len(run.trace) - 1))

    def particles(self) -> np.ndarray:
        """(n, 3) the particles' centres now."""
        return self._runner().sphere_positions()

    # -- pictures ------------------------------------------------------------------------------

    def render_row(self, run: PhysicalRun, row: int) -> np.ndarray:
        """(H, W, 3) uint8: the head camera's picture of ``run``'s row ``row`` (the scene is
        re-posed kinematically: call after the execution, before the next :meth:`start`)."""
        scene = self.scene
        scene.set_joint_positions(dict(zip(ARM_JOINTS, map(float, run.q[row]), strict=True)))
        for slot, P in run.poses.items():
            scene.set_object_pose(slot, P[row])
        spheres = self._runner().spheres
        import sapien

        for s, p in zip(spheres, run.spheres[row], strict=False):
            s.set_pose(sapien.Pose(np.asarray(p, dtype=np.float32)))
        return scene.render(points_of=()).color  # a picture to look at: no points mapped


def strip_rows(run: PhysicalRun, allowed: Sequence[tuple[str, str]] = ()) -> dict[str, int]:
    """The rows of a strip: ``first``, ``contact`` (the first row where o1 touches an object the
    skill may touch, else any object or the table, else the middle row) and ``last``."""
    pairs = {frozenset(p) for p in allowed}
    contact = None
    for rank in (0, 1):
        for i, now in enumerate(run.touching):
            if any((rank == 0 and frozenset((a, b)) in pairs)
                   or (rank == 1 and "o1" in (a, b) and k != "robot-object")
                   for k, a, b in now):
                contact = i
                break
        if contact is not None:
            break
    n = len(run.q)
    return {"first": 0, "contact": (n - 1) // 2 if contact is None else contact, "last": n - 1}


def save_strip(world: PhysicalWorld, run: PhysicalRun, path: str | os.PathLike,
               allowed: Sequence[tuple[str, str]] = (), title: str | None = None) -> Path:
    """Write a PNG of the first, contact and last frame of ``run`` side by side (atomically)."""
    from PIL import Image, ImageDraw

    rows = strip_rows(run, allowed)
    frames = [world.render_row(run, r) for r in rows.values()]
    img = np.concatenate(frames, axis=1)
    pad = 22 if title else 0
    canvas = Image.new("RGB", (img.shape[1], img.shape[0] + pad + 16), "white")
    canvas.paste(Image.fromarray(img), (0, pad))
    draw = ImageDraw.Draw(canvas)
    if title:
        draw.text((6, 4), title, fill="black")
    w = frames[0].shape[1]
    for k, (name, r) in enumerate(rows.items()):
        draw.text((k * w + 6, pad + img.shape[0] + 2), f"{name}: t = {run.t[r] - run.t[0]:.2f} s",
                  fill="black")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".png.tmp")
    os.close(fd)
    canvas.save(tmp, format="PNG")
    os.replace(tmp, path)
    return path


def contact_failures(run: PhysicalRun, allowed: Sequence[tuple[str, str]], table_z: float,
                     held: str = "o1") -> list[str]:
    """Why the contacts of ``run`` fail a skill (empty: none do); see the module docstring.

    ``allowed``: the object pairs that may touch during the skill; the arm may touch the objects
    paired with ``held`` there (the skill's targets)."""
    pairs = {frozenset(p) for p in allowed}
    targets = {b if a == held else a for a, b in allowed if held in (a, b)}
    out: dict[str, None] = {}
    for now in run.touching:
        for kind, a, b in now:
            if kind in ("robot-table", "robot-ground"):
                out[f"arm-{b}:{a}"] = None
            elif kind == "robot-object" and b not in targets:
                out[f"arm-{b}:{a}"] = None
            elif kind == "object-object" and frozenset((a, b)) not in pairs:
                out[f"{a}-{b}"] = None
            elif kind == "object-ground":
                out[f"knocked_off:{a}"] = None
    for slot, P in run.poses.items():  # object frames sit at the objects' bottoms
        if P[-1][2, 3] < table_z - OFF_TABLE:
            out[f"knocked_off:{slot}"] = None
    return list(out)

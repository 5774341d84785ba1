"""What every task declares, and the geometry its rules are written in.

A task (one module per task, ManiSkill-style) is a :class:`Task` subclass that declares

- its ``skills`` in execution order (``("push_prep", "push")``),
- its three :class:`ObjectSet` (slots ``o1`` the held object, ``o2``, ``o3``),
- its ``affordance_parts``: per slot, the object's affordance-bearing parts, the ones the task's
  interactions touch (the paper's Fig. 6: a cup's bottom, a can's top, a screwdriver's tip), each
  the union of some catalogue part labels (:mod:`skillprior.sim.world.objects`). Every object also
  has
  the implicit part :data:`WHOLE` (all its points), always first: the *task parts* of a slot are
  ``(WHOLE, *affordance names)`` (:attr:`Task.task_part_names`), the same in every object set, so
  that a task's features line up across demos. A distractor has no affordance part: it is one
  part, the whole object,
- its ``rules``: per skill, one :class:`Goal` per translational component, a linear function of
  task-part features (:func:`pos`, :func:`size`) plus a constant. The rule's terms are the
  ground truth for feature relevance,
- how a demo starts (:meth:`Task.sample_layout`), the via points and timing of each skill
  (:meth:`Task.waypoints`), how objects move (:meth:`Task.move_objects`) and a success check
  (:meth:`Task.success`) that only needs object poses and hand poses, so that it can judge a
  learned skill's execution as well as a demonstration.

Features (the paper's Sec. III-B, and :mod:`skillprior.features.object`)
-------------------------------------------------------------------------
For a skill that starts at time step ``s``: every task part of every object (the whole object,
then its affordance parts) is taken at the object's pose at ``s``; its points are mapped to
``base_link`` and an axis-aligned box is fitted. The *task frame* has ``base_link``'s axes and
its origin at the hand's position at ``s`` (the skill's initial hand position). Per part::

    pos(o, part, a) = box centre along a − hand position at s along a
    size(o, part, a) = box extent along a                                   (a ∈ x, y, z)

The demonstrator computes them from the object's recorded point-cloud model and its ground-truth
catalogue labels (``ObjectTrack.points`` / ``gt_part`` / ``part_names`` in the dataset) mapped to
the task parts by :meth:`Task.affordance_labels`, so anyone can recompute them from the file.
Per slot, M grows by 6 · (1 + number of affordance parts). A skill's *demonstrated goal* per
component is ``hand_pos[e] − hand_pos[s]`` with ``(s, e)`` the skill's segment;
the rule says ``goal_c = Σ coef · feature + offset + noise``.

Rules are built from :class:`Linear` expressions::

    Goal(pos("o2", "top", "z") - pos("o1", "bottom", "z") + 0.003)
    Goal(0.6 * size("o2", WHOLE, "x"))
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np
from scipy.spatial.transform import Rotation

from skillprior.data.affordance import affordance_labels
from skillprior.names import WHOLE
from skillprior.sim.world.objects import ObjectModel, make_object

AXES = ("x", "y", "z")
KINDS = ("pos", "len")
SLOTS = ("o1", "o2", "o3")
FeatureKey = tuple[str, str, str, str]  # (object slot, part, kind, axis)

DEFAULT_GOAL_NOISE = 0.003
"""Standard deviation (m) of the teacher's error on each goal component (a few mm)."""
NOISE_CLIP = 2.5
"""Goal noise is a normal draw clipped at this many standard deviations (so it is bounded)."""

POSITION_TOLERANCE = 0.02
"""m: how far a part may end from where the task's purpose puts it, in the success and prep
checks that compare such positions (tilt's pivot edge, wipe's sponge at the surface's ends). The
paper (Sec. V-D) counts prep skills that stopped "a couple of centimeters" short of contact as
failures, so an error of 2 cm or more fails. Fixed from that sentence, not from any run."""
MIN_STROKE_FRACTION = 0.5
"""The share of a task's nominal stroke a skill must cover (wipe's travel along the surface,
cut's draw-back while the blade is in the object): half of it, or the stroke did not happen."""


# --------------------------------------------------------------------------------------------
# Linear expressions in part features
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Linear:
    """``Σ coef · feature + const`` over part features; supports +, −, and scaling by numbers."""

    coefs: Mapping[FeatureKey, float] = field(default_factory=dict)
    const: float = 0.0

    def __post_init__(self) -> None:
        clean = {}
        for key, c in self.coefs.items():
            obj, part, kind, axis = key
            if obj not in SLOTS or kind not in KINDS or axis not in AXES or not part:
                raise ValueError(f"bad feature key {key!r}")
            if abs(c) > 1e-12:
                clean[key] = float(c)
        object.__setattr__(self, "coefs", MappingProxyType(dict(sorted(clean.items()))))
        object.__setattr__(self, "const", float(self.const))

    def _combine(self, other: Linear | float, sign: float) -> Linear:
        if isinstance(other, Linear):
            coefs = dict(self.coefs)
            for k, c in other.coefs.items():
                coefs[k] = coefs.get(k, 0.0) + sign * c
            return Linear(coefs, self.const + sign * other.const)
        if isinstance(other, int | float):
            return Linear(self.coefs, self.const + sign * float(other))
        return NotImplemented

    def __add__(self, other):
        return self._combine(other, 1.0)

    __radd__ = __add__

    def __sub__(self, other):
        return self._combine(other, -1.0)

    def __rsub__(self, other):
        return (-self)._combine(other, 1.0)

    def __neg__(self) -> Linear:
        return self * -1.0

    def __mul__(self, k):
        if not isinstance(k, int | float):
            return NotImplemented
        return Linear({key: k * c for key, c in self.coefs.items()}, k * self.const)

    __rmul__ = __mul__

    def __call__(self, features: PartFeatures) -> float:
        """The expression's value for the given task-frame features."""
        return self.const + sum(c * features.value(k) for k, c in self.coefs.items())

    def terms(self) -> list[dict[str, Any]]:
        """The relevance terms: ``[{"object", "part", "kind", "axis", "coef"}, ...]``."""
        return [
            {"object": o, "part": p, "kind": k, "axis": a, "coef": c}
            for (o, p, k, a), c in self.coefs.items()
        ]

    def __str__(self) -> str:
        out = []
        for (o, p, k, a), c in self.coefs.items():
            name = f"{k}({o}.{p}.{a})"
            coef = "" if abs(abs(c) - 1) < 1e-12 else f"{abs(c):.3g}·"
            out.append(("− " if c < 0 else "+ ") + coef + name)
        if self.const or not out:
            out.append(("− " if self.const < 0 else "+ ") + f"{abs(self.const):.3g}")
        text = " ".join(out)
        return text[2:] if text.startswith("+ ") else "−" + text[2:]


def pos(obj: str, part: str, axis: str) -> Linear:
    """The position feature: ``part``'s box centre along ``axis``, relative to the hand."""
    return Linear({(obj, part, "pos", axis): 1.0})


def size(obj: str, part: str, axis: str) -> Linear:
    """The length feature: ``part``'s box extent along ``axis``."""
    return Linear({(obj, part, "len", axis): 1.0})


ZERO = Linear()


@dataclass(frozen=True)
class Goal:
    """The rule of one translational component of one skill.

    ``expr``: the hand's displacement over the skill as a function of part features (its terms
    are the relevant features). ``noise``: standard deviation of the teacher's error (m), a normal
    draw clipped at :data:`NOISE_CLIP` sd. ``spread``: half-width (m) of an extra uniform random
    term that no feature explains (e.g. a random push distance).
    """

    expr: Linear = ZERO
    noise: float = DEFAULT_GOAL_NOISE
    spread: float = 0.0

    @property
    def bound(self) -> float:
        """The largest deviation of a demonstrated goal from ``expr`` (m)."""
        return NOISE_CLIP * self.noise + self.spread

    def sample_error(self, rng: np.random.Generator) -> float:
        e = float(np.clip(rng.normal(0.0, 1.0), -NOISE_CLIP, NOISE_CLIP)) * self.noise
        if self.spread:
            e += float(rng.uniform(-self.spread, self.spread))
        return e


@dataclass(frozen=True)
class SkillRule:
    """One :class:`Goal` per translational component (x, y, z) of a skill."""

    x: Goal = field(default_factory=Goal)
    y: Goal = field(default_factory=Goal)
    z: Goal = field(default_factory=Goal)

    def goals(self) -> tuple[Goal, Goal, Goal]:
        return (self.x, self.y, self.z)

    def mean(self, features: PartFeatures) -> np.ndarray:
        """(3,) the rule's noise-free hand displacement in the task frame."""
        return np.array([g.expr(features) for g in self.goals()])

    def sample(self, features: PartFeatures, rng: np.random.Generator) -> np.ndarray:
        """(3,) a demonstrated displacement: the rule plus the teacher's error."""
        return self.mean(features) + np.array([g.sample_error(rng) for g in self.goals()])

    def relevance(self) -> dict[str, list[dict[str, Any]]]:
        """``{"x": terms, "y": terms, "z": terms}`` (the dataset's relevance layout)."""
        return {a: g.expr.terms() for a, g in zip(AXES, self.goals(), strict=True)}

    def describe(self) -> dict[str, dict[str, Any]]:
        """JSON-able full rule: terms, offset, noise sd and spread per component."""
        return {
            a: {"terms": g.expr.terms(), "offset": g.expr.const, "noise_sd": g.noise,
                "spread": g.spread, "bound": g.bound, "formula": str(g.expr)}
            for a, g in zip(AXES, self.goals(), strict=True)
        }


# --------------------------------------------------------------------------------------------
# Objects and object sets
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ObjectChoice:
    """A catalogue object, optionally resized (``make_object`` keywords), in a role."""

    name: str
    role: str
    size: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""

    def build(self) -> ObjectModel:
        return make_object(self.name, **dict(self.size))

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "role": self.role, "size": dict(self.size),
                "label": self.label or self.name}


@dataclass(frozen=True)
class ObjectSet:
    """The three objects of a scene: ``o1`` (held), ``o2``, ``o3``."""

    o1: ObjectChoice
    o2: ObjectChoice
    o3: ObjectChoice

    def items(self) -> list[tuple[str, ObjectChoice]]:
        return [("o1", self.o1), ("o2", self.o2), ("o3", self.o3)]

    def describe(self) -> dict[str, dict[str, Any]]:
        return {slot: c.describe() for slot, c in self.items()}


# --------------------------------------------------------------------------------------------
# Poses and part geometry
# --------------------------------------------------------------------------------------------


def vec(*xs: float) -> np.ndarray:
    """A float64 vector of the given numbers."""
    return np.array(xs, dtype=np.float64)


def rot(axis: str, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` (rad) about the base axis ``"x"``, ``"y"`` or ``"z"``."""
    return Rotation.from_euler(axis, angle).as_matrix()


def pose(rotation: np.ndarray | None = None, translation: Sequence[float] = (0, 0, 0)
         ) -> np.ndarray:
    """(4, 4) homogeneous matrix."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) → unit wxyz quaternions (..., 4) with w ≥ 0."""
    q = Rotation.from_matrix(np.asarray(R).reshape(-1, 3, 3)).as_quat()  # xyzw
    q = np.concatenate([q[:, 3:], q[:, :3]], axis=1)
    q = np.where(q[:, :1] < 0, -q, q)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(*np.shape(R)[:-2], 4)


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """wxyz quaternions (..., 4) → rotation matrices (..., 3, 3)."""
    q = np.asarray(q, dtype=np.float64)
    flat = q.reshape(-1, 4)
    R = Rotation.from_quat(np.concatenate([flat[:, 1:], flat[:, :1]], axis=1)).as_matrix()
    return R.reshape(*q.shape[:-1], 3, 3)


def poses_to_xyzwxyz(T: np.ndarray) -> np.ndarray:
    """(T, 4, 4) → (T, 7) xyz + wxyz."""
    return np.concatenate([T[:, :3, 3], quat_wxyz(T[:, :3, :3])], axis=1)


def xyzwxyz_to_poses(x: np.ndarray) -> np.ndarray:
    """(T, 7) xyz + wxyz → (T, 4, 4)."""
    x = np.asarray(x, dtype=np.float64)
    T = np.tile(np.eye(4), (len(x), 1, 1))
    T[:, :3, :3] = matrix_from_quat(x[:, 3:])
    T[:, :3, 3] = x[:, :3]
    return T


def transform(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (..., 3) mapped by the pose T (4, 4)."""
    return points @ T[:3, :3].T + T[:3, 3]


class Geometry:
    """Exact part geometry of one object model (mesh vertices per part), for success checks."""

    def __init__(self, model: ObjectModel) -> None:
        self.model = model
        faces = np.asarray(model.mesh.faces)
        verts = np.asarray(model.mesh.vertices, dtype=np.float64)
        self._part_vertices = {
            name: verts[np.unique(faces[model.face_part == i])]
            for i, name in enumerate(model.part_names)
        }
        self.vertices = verts
        self.hull = np.asarray(model.mesh.convex_hull.vertices, dtype=np.float64)

    def part_vertices(self, part: str) -> np.ndarray:
        try:
            return self._part_vertices[part]
        except KeyError:
            raise KeyError(f"{self.model.name} has no part {part!r}; "
                           f"parts: {self.model.part_names}") from None

    def part_box(self, part: str, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centre (3,) and extent (3,) of the part's axis-aligned box in base at pose T."""
        p = transform(T, self.part_vertices(part))
        lo, hi = p.min(axis=0), p.max(axis=0)
        return (lo + hi) / 2, hi - lo

    def bounds(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Low and high corner (3,) of the whole object's box in base at pose T."""
        p = transform(T, self.hull)
        return p.min(axis=0), p.max(axis=0)

    def bounds_along(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Low / high corners (N, 3) of the whole object's box for poses T (N, 4, 4)."""
        p = np.einsum("nij,pj->npi", T[:, :3, :3], self.hull) + T[:, None, :3, 3]
        return p.min(axis=1), p.max(axis=1)


def place_pose(model: ObjectModel, x: float, y: float, yaw: float, table_z: float,
               flip: bool = False) -> np.ndarray:
    """(4, 4) pose standing ``model`` on the table at (x, y) rotated by ``yaw``
    (upside down about its own x axis if ``flip``); its lowest point touches the table."""
    R = rot("z", yaw)
    if flip:
        R = R @ rot("x", math.pi)
    lowest = float((np.asarray(model.mesh.vertices) @ R.T)[:, 2].min())
    return pose(R, (x, y, table_z - lowest))


def footprint_radius(model: ObjectModel) -> float:
    """Radius of the object's footprint (half the diagonal of its x-y extent)."""
    return 0.5 * float(np.hypot(*model.extents[:2]))


# --------------------------------------------------------------------------------------------
# Features in the task frame
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ObjectParts:
    """An object's point-cloud model (object frame) with a ground-truth part label per point."""

    points: np.ndarray  # (P, 3)
    labels: np.ndarray  # (P,) int, index into part_names
    part_names: tuple[str, ...]


class PartFeatures:
    """Part boxes of all objects at one instant, in the task frame with origin ``origin``.

    ``boxes[slot][part] = (centre (3,), extent (3,))`` in base_link (absolute); features are
    read through :meth:`value` / :meth:`pos` / :meth:`len` (relative to ``origin``). From
    :meth:`from_clouds` the parts are :data:`WHOLE`, every catalogue part of the cloud's labels
    and, given a task, the task's affordance parts (the rules read these; way points may also
    use catalogue parts).
    """

    def __init__(self, boxes: Mapping[str, Mapping[str, tuple[np.ndarray, np.ndarray]]],
                 origin: np.ndarray) -> None:
        self.boxes = boxes
        self.origin = np.asarray(origin, dtype=np.float64)

    @classmethod
    def from_clouds(cls, parts: Mapping[str, ObjectParts], poses: Mapping[str, np.ndarray],
                    origin: np.ndarray, task: Task | None = None) -> PartFeatures:
        """Boxes of each part's cloud points at ``poses`` (slot → (4, 4)); see module docs.

        ``parts[slot]`` carries catalogue labels. The boxes are :data:`WHOLE` (all points), each
        catalogue part, and with ``task`` each of the slot's affordance parts
        (:meth:`Task.affordance_labels`), which the task's rules refer to.
        """

        def box(pts: np.ndarray, slot: str, name: str) -> tuple[np.ndarray, np.ndarray]:
            if len(pts) == 0:
                raise ValueError(f"{slot}: part {name!r} has no points in the cloud model")
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            return (lo + hi) / 2, hi - lo

        boxes: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
        for slot, op in parts.items():
            world = transform(poses[slot], op.points)
            boxes[slot] = {WHOLE: box(world, slot, WHOLE)}
            for i, name in enumerate(op.part_names):
                boxes[slot][name] = box(world[op.labels == i], slot, name)
            if task is not None:
                labels = task.affordance_labels(slot, op.part_names, op.labels)
                for i, name in enumerate(task.task_part_names[slot][1:]):
                    boxes[slot][name] = box(world[labels == i], slot, name)
        return cls(boxes, origin)

    def _box(self, obj: str, part: str) -> tuple[np.ndarray, np.ndarray]:
        try:
            return self.boxes[obj][part]
        except KeyError:
            known = {k: sorted(v) for k, v in self.boxes.items()}
            raise KeyError(f"no part {obj}.{part}; known: {known}") from None

    def pos(self, obj: str, part: str) -> np.ndarray:
        """(3,) box centre relative to the origin (the task-frame position feature)."""
        return self._box(obj, part)[0] - self.origin

    def abs_pos(self, obj: str, part: str) -> np.ndarray:
        """(3,) box centre in base_link."""
        return self._box(obj, part)[0].copy()

    def len(self, obj: str, part: str) -> np.ndarray:
        """(3,) box extent."""
        return self._box(obj, part)[1].copy()

    def value(self, key: FeatureKey) -> float:
        obj, part, kind, axis = key
        a = AXES.index(axis)
        return float(self.pos(obj, part)[a] if kind == "pos" else self.len(obj, part)[a])

    def low(self, obj: str, part: str) -> np.ndarray:
        """(3,) the box's low corner in base_link."""
        c, e = self._box(obj, part)
        return c - e / 2

    def high(self, obj: str, part: str) -> np.ndarray:
        """(3,) the box's high corner in base_link."""
        c, e = self._box(obj, part)
        return c + e / 2


# --------------------------------------------------------------------------------------------
# Motion: way points, layouts, rollouts
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Waypoint:
    """A key pose of the hand path (tool frame in base_link).

    ``pos`` (3,); ``rot`` (3, 3) or None (keep the previous orientation); ``duration``: nominal
    seconds from the previous way point (the tasks take it from the move's length,
    :mod:`skillprior.sim.tasks.motion`; the demonstrator scales a skill's durations by a pace
    factor, ±15 %, and each by ±8 %); ``stop``: the
    hand comes to rest here (the last way point always does); ``pivot``: when given, the hand
    turns about an axis through this point while it rotates from the previous orientation to
    ``rot`` (it moves on the arc, e.g. holding a box tipped over its edge) and drifts to ``pos``;
    ``wobble``: scale (per axis, or one number) of the teacher's smooth few-mm deviation between
    way points (0 for none, e.g. along a surface held in contact).
    """

    pos: np.ndarray
    duration: float
    rot: np.ndarray | None = None
    stop: bool = False
    pivot: np.ndarray | None = None
    wobble: float | tuple[float, float, float] = 1.0


@dataclass
class Layout:
    """How a demo starts: the hand's pose, the grasp, the other objects' poses (base_link).

    ``grasp`` is ``T_tool_o1``: o1's pose in the tool frame (o1 moves rigidly with the hand).
    ``capture`` is where o1 stood on the table when the head Kinect modelled it.
    """

    hand: np.ndarray  # (4, 4)
    grasp: np.ndarray  # (4, 4)
    poses: dict[str, np.ndarray]  # "o2", "o3" → (4, 4)
    capture: np.ndarray  # (4, 4) o1 on the table

    def object_poses(self) -> dict[str, np.ndarray]:
        return {"o1": self.hand @ self.grasp, **self.poses}


@dataclass
class SkillContext:
    """What a task sees when the demonstrator plans one skill."""

    skill: str
    features: PartFeatures  # at the skill's start, origin at the hand's position then
    hand: np.ndarray  # (4, 4) hand pose at the skill's start
    poses: dict[str, np.ndarray]  # slot → (4, 4) object poses at the skill's start
    grasp: np.ndarray  # (4, 4) T_tool_o1
    geometry: dict[str, Geometry]
    table_z: float


@dataclass
class Rollout:
    """A hand trajectory and the object poses it caused (a demo, or a skill's execution)."""

    hand: np.ndarray  # (T, 4, 4)
    poses: dict[str, np.ndarray]  # slot → (T, 4, 4)
    segments: dict[str, tuple[int, int]]
    geometry: dict[str, Geometry]
    table_z: float
    touching: dict[frozenset, np.ndarray] | None = None
    """Executed in PhysX: object pair (frozenset of two slots) → (T,) bool, in contact at each
    sample; None for a kinematic rollout (a demo)."""
    particles: np.ndarray | None = None
    """Executed in PhysX with particles (pouring): (n, 3) their centres at the end."""


@dataclass
class Success:
    """A success check's verdict, the numbers it was based on and the names of its terms that
    failed (``failed``; empty where the check does not name them)."""

    ok: bool
    details: dict[str, float] = field(default_factory=dict)
    failed: tuple[str, ...] = ()

    @classmethod
    def of(cls, terms: Mapping[str, bool], details: Mapping[str, float] | None = None
           ) -> Success:
        """ok = every term holds; ``failed`` = the names of those that do not (in order)."""
        failed = tuple(name for name, holds in terms.items() if not holds)
        return cls(not failed, dict(details or {}), failed)

    def __bool__(self) -> bool:
        return self.ok


BAND_UNITS = ("length", "angle", "fraction", "flag", "count")
"""What a :class:`Band`'s number measures (the refinement's reward scales each differently)."""


@dataclass(frozen=True)
class Ref:
    """A band edge the check computes per rollout: ``scale · details[detail] + offset`` (e.g.
    the bowl's radius less 5 mm)."""

    detail: str
    scale: float = 1.0
    offset: float = 0.0

    def value(self, details: Mapping[str, float]) -> float:
        """The edge for one check's ``details``; KeyError naming the missing detail."""
        if self.detail not in details:
            raise KeyError(f"band edge: the details have no {self.detail!r} "
                           f"(they have {sorted(details)})")
        return self.scale * float(details[self.detail]) + self.offset


Bound = float | Ref
"""A band edge: a number, or a :class:`Ref` to the check's details."""


@dataclass(frozen=True)
class Band:
    """One term of a success or prep check: where the number ``details[detail]`` must lie.

    ``term``: the term's name (the key in :meth:`Success.of`'s terms; ``detail`` defaults to
    it). Either an interval, ``low <= value <= high`` (either edge None: open), or, with
    ``centre`` and ``tol``, ``|value − centre| <= tol``; ``strict``: ``<`` instead of ``<=``.
    ``unit``: one of :data:`BAND_UNITS`; a flag is a 0/1 number with ``low = 0.5``. The tasks
    declare their checks' bands (:attr:`Task.bands`) and their checks judge with them
    (:func:`band_terms`), so a limit is written once.
    """

    term: str
    low: Bound | None = None
    high: Bound | None = None
    unit: str = "length"
    strict: bool = False
    quantity: str | None = None
    centre: Bound | None = None
    tol: Bound | None = None

    def __post_init__(self) -> None:
        if self.unit not in BAND_UNITS:
            raise ValueError(f"band {self.term!r}: unit must be one of {BAND_UNITS}, got "
                             f"{self.unit!r}")
        if (self.centre is None) != (self.tol is None):
            raise ValueError(f"band {self.term!r}: centre and tol go together")
        if self.centre is not None and (self.low is not None or self.high is not None):
            raise ValueError(f"band {self.term!r}: either low/high or centre/tol, not both")
        if self.centre is None and self.low is None and self.high is None:
            raise ValueError(f"band {self.term!r}: no edge (give low, high or centre/tol)")

    @property
    def detail(self) -> str:
        """The name of the number in the check's details."""
        return self.quantity or self.term

    def edges(self, details: Mapping[str, float]) -> tuple[float | None, float | None]:
        """(low, high) for one check's ``details`` (None: open; a centre/tol band gives
        ``centre ∓ tol``); KeyError if an edge's detail is missing."""
        if self.centre is not None:
            c, t = _bound(self.centre, details), _bound(self.tol, details)
            return c - t, c + t
        return (None if self.low is None else _bound(self.low, details),
                None if self.high is None else _bound(self.high, details))

    def holds(self, details: Mapping[str, float]) -> bool:
        """Whether ``details[detail]`` lies in the band (the check's term)."""
        if self.detail not in details:
            raise KeyError(f"band {self.term!r}: the details have no {self.detail!r} "
                           f"(they have {sorted(details)})")
        v = float(details[self.detail])
        if self.centre is not None:
            d, t = abs(v - _bound(self.centre, details)), _bound(self.tol, details)
            return bool(d < t if self.strict else d <= t)
        low, high = self.edges(details)
        if self.strict:
            return bool((low is None or v > low) and (high is None or v < high))
        return bool((low is None or v >= low) and (high is None or v <= high))


def _bound(bound: Bound, details: Mapping[str, float]) -> float:
    return bound.value(details) if isinstance(bound, Ref) else float(bound)


def band_terms(bands: Sequence[Band], details: Mapping[str, float],
               only: Sequence[str] | None = None) -> dict[str, bool]:
    """term → :meth:`Band.holds`, in the bands' order, for the bands whose number is in
    ``details`` (or, with ``only``, for exactly those terms, in that order: KeyError for a term
    that has no band)."""
    if only is None:
        return {b.term: b.holds(details) for b in bands if b.detail in details}
    by_term = {b.term: b for b in bands}
    missing = [t for t in only if t not in by_term]
    if missing:
        raise KeyError(f"no band for term(s) {missing}; bands: {list(by_term)}")
    return {t: by_term[t].holds(details) for t in only}


class LayoutRejected(RuntimeError):
    """A sampled layout could not be used (no free spot found)."""


def sample_free_spot(rng: np.random.Generator, x_range: tuple[float, float],
                     y_range: tuple[float, float], radius: float,
                     occupied: Iterable[tuple[np.ndarray, float]], gap: float = 0.03,
                     tries: int = 200) -> np.ndarray:
    """An (x, y) in the ranges whose disc of ``radius`` keeps ``gap`` from every occupied disc."""
    occupied = list(occupied)
    for _ in range(tries):
        xy = np.array([rng.uniform(*x_range), rng.uniform(*y_range)])
        if all(np.linalg.norm(xy - c[:2]) >= radius + r + gap for c, r in occupied):
            return xy
    raise LayoutRejected(f"no free spot of radius {radius:.3f} m in x {x_range}, y {y_range}")


# --------------------------------------------------------------------------------------------
# The task
# --------------------------------------------------------------------------------------------


class Task:
    """Base class of the six tasks (see the module docstring for what a task declares)."""

    name: ClassVar[str]
    skills: ClassVar[tuple[str, ...]]
    object_sets: ClassVar[tuple[ObjectSet, ...]]
    affordance_parts: ClassVar[Mapping[str, Mapping[str, tuple[str, ...]]]] = MappingProxyType({})
    """slot → ordered {task part name: the catalogue part labels it unites}; a distractor's
    mapping is empty (or the slot absent). The parts of one slot are disjoint."""
    rules: ClassVar[Mapping[str, SkillRule]]
    contacts: ClassVar[Mapping[str, frozenset[tuple[str, str]]]] = MappingProxyType({})
    """skill → object pairs that may touch during it (the cup and the can it is put on)."""
    release_at_end: ClassVar[bool] = False
    """In PhysX: the hand lets go of o1 after the last skill (and the scene settles)."""
    pass_through: ClassVar[frozenset[tuple[str, str]]] = frozenset()
    """In PhysX: object pairs that do not collide (a blade through what it cuts)."""
    particles: ClassVar[int] = 0
    """In PhysX: small spheres spawned inside o1 at the start (what is poured)."""
    hollow: ClassVar[tuple[str, ...]] = ()
    """In PhysX: slots given a hollow shell instead of their solid hulls (a bottle)."""
    bands: ClassVar[Mapping[str, tuple[Band, ...]]] = MappingProxyType({})
    """skill → the bands of its check's terms (:meth:`success` for the last skill,
    :meth:`prep_check` for a prep skill), which the check judges with: its limits, stated once
    (read through :meth:`check_bands`)."""
    table_z: float = 0.65

    def __init__(self, table_z: float = 0.65) -> None:
        self.table_z = table_z

    # -- declarations --------------------------------------------------------------------------

    @cached_property
    def task_part_names(self) -> dict[str, tuple[str, ...]]:
        """Slot → its task parts ``(WHOLE, *affordance names)``: the feature parts, in order."""
        bad = sorted(set(self.affordance_parts) - set(SLOTS))
        if bad:
            raise ValueError(f"{self.name}: affordance_parts has unknown slots {bad}; "
                             f"slots: {SLOTS}")
        return {slot: (WHOLE, *self.affordance_parts.get(slot, {})) for slot in SLOTS}

    @property
    def part_names(self) -> dict[str, tuple[str, ...]]:
        """The task parts (:attr:`task_part_names`): what features and rules are written in."""
        return self.task_part_names

    def catalogue_part_names(self, object_set: int = 0) -> dict[str, tuple[str, ...]]:
        """Slot → the catalogue part names of object set ``object_set``'s objects."""
        return {slot: c.build().part_names for slot, c in self.object_sets[object_set].items()}

    def affordance_labels(self, slot: str, catalogue_part_names: Sequence[str],
                          gt_part: np.ndarray) -> np.ndarray:
        """(P,) int64: for points with catalogue labels ``gt_part`` (P,) (indices into
        ``catalogue_part_names``, −1 = unknown), the index ``i`` of the affordance part
        (``task_part_names[slot][i + 1]``) that contains the point, −1 for points in none.

        Raises ValueError for an unknown slot, an affordance label the object lacks, or labels
        outside [−1, len(catalogue_part_names)).
        """
        if slot not in SLOTS:
            raise ValueError(f"{self.name}: unknown slot {slot!r}; slots: {SLOTS}")
        return affordance_labels(self.affordance_parts.get(slot, {}), catalogue_part_names,
                                 gt_part, where=f"{self.name}/{slot}")

    def feature_parts(self, slot: str, parts: ObjectParts) -> ObjectParts:
        """``parts`` (catalogue labels) relabelled to the slot's affordance parts: labels index
        ``task_part_names[slot][1:]``, −1 for points in none (the whole is implicit)."""
        labels = self.affordance_labels(slot, parts.part_names, parts.labels)
        return ObjectParts(parts.points, labels, self.task_part_names[slot][1:])

    def relevance(self) -> dict[str, dict[str, list[dict[str, Any]]]]:
        """skill → component → relevance terms (the ground truth)."""
        return {s: self.rules[s].relevance() for s in self.skills}

    def check(self) -> None:
        """Raise ValueError if the declarations are inconsistent."""
        if len(self.object_sets) != 3:
            raise ValueError(f"{self.name}: {len(self.object_sets)} object sets, expected 3")
        if set(self.rules) != set(self.skills):
            raise ValueError(f"{self.name}: rules for {sorted(self.rules)}, skills {self.skills}")
        if set(self.bands) != set(self.skills):
            raise ValueError(f"{self.name}: bands for {sorted(self.bands)}, skills {self.skills}")
        parts = self.task_part_names
        for slot, mapping in self.affordance_parts.items():
            seen: dict[str, str] = {}
            for name, labels in mapping.items():
                if not name or name == WHOLE:
                    raise ValueError(f"{self.name}/{slot}: bad affordance part name {name!r}")
                if not labels:
                    raise ValueError(f"{self.name}/{slot}: affordance part {name!r} unites no "
                                     "catalogue part")
                for label in labels:
                    if label in seen:
                        raise ValueError(f"{self.name}/{slot}: catalogue part {label!r} is in "
                                         f"both {seen[label]!r} and {name!r}")
                    seen[label] = name
            for k, objects in enumerate(self.object_sets):
                catalogue = dict(objects.items())[slot].build().part_names
                for name, labels in mapping.items():
                    missing = [x for x in labels if x not in catalogue]
                    if missing:
                        raise ValueError(f"{self.name}: object set {k} slot {slot} has no "
                                         f"catalogue part(s) {missing} for {name!r}")
                    if name in catalogue and tuple(labels) != (name,):
                        raise ValueError(f"{self.name}/{slot}: affordance part {name!r} "
                                         f"unites {labels}, but {name!r} is also a different "
                                         "catalogue part: rename one")
        for skill in self.skills:
            for comp, terms in self.rules[skill].relevance().items():
                for t in terms:
                    if t["part"] not in parts[t["object"]]:
                        raise ValueError(f"{self.name}/{skill}/{comp}: {t['object']} has no part "
                                         f"{t['part']!r} ({parts[t['object']]})")

    # -- behaviour (overridden by the tasks) ---------------------------------------------------

    def sample_layout(self, geometry: Mapping[str, Geometry], rng: np.random.Generator
                      ) -> Layout:
        raise NotImplementedError

    def waypoints(self, ctx: SkillContext, goal: np.ndarray, rng: np.random.Generator
                  ) -> list[Waypoint]:
        """The hand's way points for ``ctx.skill``; the last one is at ``goal`` (base_link)."""
        raise NotImplementedError

    def move_objects(self, ctx: SkillContext, hand: np.ndarray) -> dict[str, np.ndarray]:
        """Object poses (slot → (N, 4, 4)) while the hand follows ``hand`` (N, 4, 4) during
        ``ctx.skill``. Default: o1 moves rigidly with the hand, the others stay put."""
        n = len(hand)
        out = {slot: np.repeat(T[None], n, axis=0) for slot, T in ctx.poses.items()}
        out["o1"] = hand @ ctx.grasp
        return out

    def replay_objects(self, ctx: SkillContext, hand: np.ndarray) -> dict[str, np.ndarray]:
        """Object poses (slot → (N, 4, 4)) in the executor's kinematic replay of a skill
        (``execution.physics=false``), where no table pushes back. Default:
        :meth:`move_objects` (the demonstrator records those); a task whose skill turns the
        held object against the table overrides it (tilt)."""
        return self.move_objects(ctx, hand)

    def success(self, rollout: Rollout) -> Success:
        raise NotImplementedError

    def prep_check(self, skill: str, rollout: Rollout) -> Success:
        """Whether the prep skill ``skill`` left the scene ready for the skill after it (on the
        rollout up to its end; :meth:`success` judges the whole task after its last skill).
        Overridden by the tasks that have a prep skill; raises ValueError for any other."""
        raise ValueError(f"{self.name}: {skill!r} is not a prep skill of this task (skills "
                         f"{self.skills}; the last one is judged by success)")

    def check_bands(self, skill: str) -> tuple[Band, ...]:
        """The bands of ``skill``'s check (:attr:`bands`): the limits its terms state."""
        if skill not in self.skills:
            raise ValueError(f"{self.name}: unknown skill {skill!r}; skills: {self.skills}")
        if skill not in self.bands:
            raise ValueError(f"{self.name}: no bands declared for {skill!r}")
        return tuple(self.bands[skill])

    def judge(self, skill: str, rollout: Rollout) -> Success:
        """The check of ``skill``: :meth:`success` for the task's last skill, else
        :meth:`prep_check`."""
        if skill not in self.skills:
            raise ValueError(f"{self.name}: unknown skill {skill!r}; skills: {self.skills}")
        return self.success(rollout) if skill == self.skills[-1] else self.prep_check(skill,
                                                                                      rollout)

    # -- helpers -------------------------------------------------------------------------------

    def hand_start(self, rng: np.random.Generator, centre: Sequence[float],
                   spread: Sequence[float] = (0.03, 0.03, 0.03)) -> np.ndarray:
        """(3,) a start position for the hand near ``centre`` (uniform within ±spread)."""
        return np.asarray(centre, float) + rng.uniform(-1, 1, 3) * np.asarray(spread, float)

    def capture_pose(self, geometry: Geometry, rng: np.random.Generator) -> np.ndarray:
        """Where o1 stood on the table to be modelled by the head Kinect."""
        return place_pose(geometry.model, 0.72, 0.05, rng.uniform(-math.pi, math.pi),
                          self.table_z)


def min_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile 10s³ − 15s⁴ + 6s⁵ on s ∈ [0, 1]."""
    s = np.asarray(s, dtype=np.float64)
    return s**3 * (10 - 15 * s + 6 * s**2)

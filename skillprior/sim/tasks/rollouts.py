"""A demonstration's motion: its layout, a skill's way points and context, the rollout."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from skillprior.sim.tasks.features import PartFeatures
from skillprior.sim.tasks.object_geometry import Geometry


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


def min_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile 10s³ − 15s⁴ + 6s⁵ on s ∈ [0, 1]."""
    s = np.asarray(s, dtype=np.float64)
    return s**3 * (10 - 15 * s + 6 * s**2)

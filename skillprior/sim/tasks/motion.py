"""How the kinaesthetic teacher moves between way points: timing, margins, variation.

A person who guides the PR2's arm through a task does not replay a template. Their hand passes
over the objects at heights set by the objects (over a tall can it passes higher), slows down
for the last centimetres onto a surface, takes longer for a longer move, and varies a little
from one demonstration to the next. The tasks' :meth:`~skillprior.sim.tasks.task.Task.waypoints`
write their via points with the helpers below, from the exact geometry of the objects at the
skill's start (whole-object boxes, :func:`object_box`), the hand's pose and the rule's goal; the
goal itself (the last way point) is never changed. This module fixes the teacher's manner:

Timing (Fitts-like: a longer move takes longer, at a higher mean speed)
    a move of length D (m) takes ``T = REACTION + D / v`` seconds, with v the teacher's speed
    for that kind of move: :data:`FREE_SPEED` through free space, :data:`FINE_SPEED` for the
    last centimetres onto or into an object (placing, touching a surface, slicing),
    :data:`PUSH_SPEED` while pushing or wiping in contact. A turn of θ rad about the wrist or
    an edge takes ``REACTION + θ / TURN_SPEED``. On top of that the demonstrator scales the
    whole skill by a pace factor drawn per demo (a quicker or slower demonstration, which does
    not change the path's shape in normalised time) and varies each segment by a few per cent
    (:class:`~skillprior.sim.teach.demonstrator.DemonstratorConfig`: ``pace_spread``,
    ``duration_jitter``).

Margins
    clearances over objects are relative to the objects' tops (the highest point of the whole
    object's box) and to the held object's lowest point below the hand (:func:`hang`). Each
    skill draws the teacher's margin factor once, ``U(1 − MARGIN_SPREAD, 1 + MARGIN_SPREAD)``,
    and every nominal clearance of the skill is multiplied by it (:meth:`Manner.clearance`).

Variation
    via points (never the goal) get a bounded offset: a normal draw per axis clipped at
    ``NUDGE_CLIP`` sd, sd :data:`NUDGE_SD` (:meth:`Manner.nudge`); the demonstrator adds its
    smooth few-mm wobble between way points.

Every random draw comes from the skill's ``numpy.random.Generator``, so a demo's seed fixes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

REACTION = 0.45
"""s: the fixed part of every move's duration."""
FREE_SPEED = 0.20
"""m/s: a move through free space."""
FINE_SPEED = 0.06
"""m/s: the last centimetres onto or into an object."""
PUSH_SPEED = 0.10
"""m/s: pushing an object or wiping a surface in contact."""
TURN_SPEED = 1.2
"""rad/s: turning a held object (tilting a bottle, tipping a box)."""
MARGIN_SPREAD = 0.2
"""A skill's clearances are its nominal ones × U(1 − spread, 1 + spread)."""
NUDGE_SD = 0.002
"""m: sd of the bounded random offset of a via point, per axis."""
NUDGE_CLIP = 2.0
"""The offset's normal draw is clipped at this many sd."""


def move_time(a: np.ndarray, b: np.ndarray, speed: float = FREE_SPEED) -> float:
    """Nominal seconds for the hand to move from ``a`` (3,) to ``b`` (3,) at ``speed`` m/s."""
    if not speed > 0:
        raise ValueError(f"speed: must be > 0, got {speed!r}")
    return REACTION + float(np.linalg.norm(np.asarray(b, float) - np.asarray(a, float))) / speed


def turn_time(angle: float, extra: float = 0.0) -> float:
    """Nominal seconds to turn by ``angle`` rad (plus ``extra`` m of hand travel at
    :data:`FINE_SPEED`, for a turn that also moves the hand)."""
    return REACTION + abs(float(angle)) / TURN_SPEED + abs(float(extra)) / FINE_SPEED


def object_box(ctx, slot: str) -> tuple[np.ndarray, np.ndarray]:
    """Low and high corner (3,) of ``slot``'s whole-object box in base_link at the skill's
    start (exact mesh geometry, :meth:`~skillprior.sim.tasks.object_geometry.Geometry.bounds`)."""
    return ctx.geometry[slot].bounds(ctx.poses[slot])


def hang(ctx, slot: str = "o1") -> float:
    """How far (m) the held object reaches below the hand at the skill's start (≥ 0 when it
    hangs below the tool frame)."""
    return float(ctx.hand[2, 3] - object_box(ctx, slot)[0][2])


@dataclass(frozen=True)
class Manner:
    """The teacher's manner during one skill: a margin factor and the generator of its
    bounded variation (draw with :meth:`draw`, once per skill)."""

    margin: float
    rng: np.random.Generator

    @classmethod
    def draw(cls, rng: np.random.Generator) -> Manner:
        return cls(float(rng.uniform(1.0 - MARGIN_SPREAD, 1.0 + MARGIN_SPREAD)), rng)

    def clearance(self, nominal: float) -> float:
        """The teacher's clearance (m) for a nominal one."""
        return self.margin * float(nominal)

    def nudge(self, scale: float | tuple[float, float, float] = 1.0) -> np.ndarray:
        """(3,) a bounded random offset for a via point (per-axis ``scale`` × :data:`NUDGE_SD`
        × a normal draw clipped at :data:`NUDGE_CLIP`)."""
        z = np.clip(self.rng.normal(0.0, 1.0, 3), -NUDGE_CLIP, NUDGE_CLIP)
        return z * NUDGE_SD * np.broadcast_to(np.asarray(scale, float), (3,))

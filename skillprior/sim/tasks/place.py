"""place: put the held cup on top of a can (one skill, ``place``).

Objects (o1 held, o2 target, o3 distractor)
-------------------------------------------
===  ==========================  ====================  ==========================
set  o1 (grasped)                o2 (target)           o3 (distractor)
===  ==========================  ====================  ==========================
0    cup (rim 8 cm, no handle)   large_can             knife
1    tall cup (7 cm × 9 cm)      small_can             spatula
2    mug without handle          tuna_can              short knife (18 cm)
===  ==========================  ====================  ==========================

Parts (task parts: the whole object first, then its affordance parts; catalogue labels in
brackets): o1 whole, bottom [bottom]; o2 whole, top [top]; o3 whole (a distractor). 5 parts,
M = 6 · 5 = 30 features per component; 6 of the 90 (feature, component) pairs are relevant.

The demonstration
-----------------
The hand starts holding the cup by its body (tool x forward, z up; grasp height and offset vary
by a few mm to a cm), about 0.55 m in front of the robot and 0.93 m up. It moves over the can,
then down, and sets the cup's bottom on the centre of the can's top. The can stays put.

Rule (hand displacement over the skill, task frame; ± 3 mm sd noise per component)::

    place  x = pos(o2.top.x) − pos(o1.bottom.x)
           y = pos(o2.top.y) − pos(o1.bottom.y)
           z = pos(o2.top.z) − pos(o1.bottom.z) + 0.003

i.e. the cup's bottom goes to the centre of the supporting surface (3 mm above it, released).
Success: the cup's lowest point is within [−5, +15] mm of the
can's top and the centre of its bottom lies within half the top's width of the top's centre;
executed in PhysX (the hand lets go at the end and the scene settles) it must also rest on the
can (in contact with it at the end).

Via points (from the objects' exact boxes at the skill's start; the last way point is the goal)::

    over  = (goal x, goal y, can top + cup below hand + c),  c = 5 cm × U(0.8, 1.2)
            (+ a bounded ±4 mm nudge); passed through, not stopped at
    goal  = the rule's goal (the hand stops)

so over a tall can the hand passes higher, and the descent onto the can is the teacher's
clearance. If the hand starts lower than ``over``, it first lifts straight up to that height.
Durations (:mod:`skillprior.sim.tasks.motion`): a move of length D takes 0.45 s + D / v, with
v = 0.20 m/s to ``over`` and 0.06 m/s for the descent onto the can (a longer move takes
longer); the demonstrator adds a per-demo pace (±15 %) and ±8 % per segment.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from skillprior.geometry import pose, rot, vec
from skillprior.sim.tasks.motion import (
    FINE_SPEED,
    Manner,
    hang,
    move_time,
    object_box,
)
from skillprior.sim.tasks.object_geometry import footprint_radius, place_pose
from skillprior.sim.tasks.object_sets import ObjectChoice, ObjectSet
from skillprior.sim.tasks.outcomes import Band, Ref, Success, band_terms
from skillprior.sim.tasks.rollouts import Layout, Rollout, SkillContext, Waypoint, sample_free_spot
from skillprior.sim.tasks.rules import Goal, SkillRule, pos
from skillprior.sim.tasks.task import Task

HAND_START = (0.55, -0.22, 0.93)
CARRY_CLEARANCE = 0.05  # the cup's bottom over the can's top while carried over it (nominal)

BANDS = MappingProxyType({
    "place": (Band("height_above_top", -0.005, 0.015), Band("centre_offset",
                                                            high=Ref("offset_limit")),
              Band("rests_on_target", 0.5, unit="flag")),
})
"""The check's bands (:attr:`Task.bands`): what :meth:`PlaceTask.success` judges with (the cup's
lowest point −5 to +15 mm from the can's top, its bottom's centre within ``offset_limit`` of the
top's; in PhysX it rests on the can)."""


class PlaceTask(Task):
    name = "place"
    skills = ("place",)
    object_sets = (
        ObjectSet(
            ObjectChoice("cup", "grasped", {"handle": False}, "cup"),
            ObjectChoice("large_can", "target"),
            ObjectChoice("knife", "distractor"),
        ),
        ObjectSet(
            ObjectChoice("cup", "grasped", {"handle": False, "top_diameter": 0.070,
                                            "bottom_diameter": 0.055, "height": 0.090},
                         "tall cup"),
            ObjectChoice("small_can", "target"),
            ObjectChoice("spatula", "distractor"),
        ),
        ObjectSet(
            ObjectChoice("mug", "grasped", {"handle": False}, "mug without handle"),
            ObjectChoice("tuna_can", "target"),
            ObjectChoice("knife", "distractor", {"length": 0.18, "handle_length": 0.08},
                         "short knife"),
        ),
    )
    affordance_parts = MappingProxyType({
        "o1": {"bottom": ("bottom",)},
        "o2": {"top": ("top",)},
    })
    rules = MappingProxyType({
        "place": SkillRule(
            x=Goal(pos("o2", "top", "x") - pos("o1", "bottom", "x")),
            y=Goal(pos("o2", "top", "y") - pos("o1", "bottom", "y")),
            z=Goal(pos("o2", "top", "z") - pos("o1", "bottom", "z") + 0.003),
        )
    })
    contacts = MappingProxyType({"place": frozenset({("o1", "o2")})})
    bands = BANDS
    release_at_end = True

    def sample_layout(self, geometry, rng):
        cup, can, other = (geometry[s].model for s in ("o1", "o2", "o3"))
        can_xy = np.array([rng.uniform(0.64, 0.80), rng.uniform(-0.20, 0.10)])
        T_can = place_pose(can, *can_xy, rng.uniform(-math.pi, math.pi), self.table_z)
        hand_p = self.hand_start(rng, HAND_START)
        other_xy = sample_free_spot(
            rng, (0.55, 0.95), (-0.32, 0.35), footprint_radius(other),
            [(can_xy, footprint_radius(can)), (hand_p[:2], 0.06)], gap=0.05)
        T_other = place_pose(other, *other_xy, rng.uniform(-math.pi, math.pi), self.table_z)
        hand = pose(None, hand_p)
        height = float(cup.extents[2])
        # the cup's axis between the fingers, held at 40-60 % of its height
        cup_T = pose(rot("z", rng.uniform(-math.pi, math.pi)),
                     hand_p + vec(rng.uniform(-0.005, 0.005), 0.0,
                               -height * rng.uniform(0.4, 0.6)))
        return Layout(hand=hand, grasp=np.linalg.inv(hand) @ cup_T,
                      poses={"o2": T_can, "o3": T_other},
                      capture=self.capture_pose(geometry["o1"], rng))

    def waypoints(self, ctx: SkillContext, goal, rng):
        # see "Via points" in the module docstring
        m = Manner.draw(rng)
        start = ctx.hand[:3, 3]
        top = object_box(ctx, "o2")[1][2]  # the can's top
        carry = max(top + hang(ctx) + m.clearance(CARRY_CLEARANCE), goal[2] + 0.02)
        over = vec(goal[0], goal[1], carry) + m.nudge((1.0, 1.0, 0.5))
        out = []
        if carry > start[2] + 0.01:  # the hand starts lower than it must pass: lift first
            lift = vec(start[0], start[1], carry)
            out.append(Waypoint(lift, move_time(start, lift)))
            start = lift
        return [
            *out,
            Waypoint(over, move_time(start, over)),
            Waypoint(goal, move_time(over, goal, FINE_SPEED), stop=True, wobble=(1.0, 1.0, 0.5)),
        ]

    def success(self, rollout: Rollout) -> Success:
        g = rollout.geometry
        cup_T, can_T = rollout.poses["o1"][-1], rollout.poses["o2"][-1]
        bottom_c, _ = g["o1"].part_box("bottom", cup_T)
        top_c, top_e = g["o2"].part_box("top", can_T)
        lowest = g["o1"].bounds(cup_T)[0][2]
        height = float(lowest - (top_c[2] + top_e[2] / 2))
        offset = float(np.linalg.norm(bottom_c[:2] - top_c[:2]))
        limit = 0.5 * float(min(top_e[:2]))
        details = {"height_above_top": height, "centre_offset": offset, "offset_limit": limit}
        if rollout.touching is not None:  # in PhysX: released and settled, it rests on the can
            details["rests_on_target"] = float(bool(rollout.touching[frozenset(("o1", "o2"))][-1]))
        return Success.of(band_terms(self.bands["place"], details), details)

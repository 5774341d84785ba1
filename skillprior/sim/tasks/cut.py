"""cut: cut through a banana with a knife (``cut_prep``, then ``cut``).

Objects (o1 held knife, o2 cut, o3 distractor)
----------------------------------------------
===  ===================================  =========================  ========================
set  o1 (tool)                            o2 (target)                o3 (distractor)
===  ===================================  =========================  ========================
0    knife (21.5 cm, blade 12.5 cm)       banana                     mustard_bottle
1    long knife (26 cm, blade 16 cm)      small banana (16 cm)       small mustard (15 cm)
2    short knife (18 cm, blade 10 cm)     large banana (22 cm)       tall mustard (22 cm)
===  ===================================  =========================  ========================

Parts (task parts: the whole object first, then its affordance parts; catalogue labels in
brackets): o1 whole, blade [blade]; o2 whole, cut_region [middle: the central quarter of the
banana's arc, where the blade goes through]; o3 whole (a distractor). 5 parts,
M = 6 · 5 = 30 features per component; 17 of the 2 · 90 (feature, component) pairs are
relevant.

The demonstration
-----------------
The knife is held by its handle, level, blade down and pointing forward (the gripper pitched
45° down, its tool frame 3 mm over the handle's top so that the fingertips stay above the edge:
:data:`GRASP_ABOVE_HANDLE`; grasp offset along the handle ±1 cm). The banana lies across the
knife's direction (yaw 90° ± 15°, curving either way). ``cut_prep`` brings the blade from
above to 1.5 cm over the cut region's top, the blade's centre over the cut region's centre.
``cut`` goes down through the banana to the table while drawing the knife back by half its
blade length, so the blade's length matters. The banana is not split (it stays put).

Via points (from the objects' exact boxes at the skill's start: the banana's top, the blade's
edge below the hand; the last way point is the goal)::

    cut_prep  above = (goal x, goal y, banana top + edge below hand + c), c = 6 cm × U(0.8, 1.2)
                      (+ a bounded nudge), passed through; then down onto the goal at 0.06 m/s
    cut       touch = the edge on the banana's top, 15 % of the draw-back done, at the goal's y
                      (0.06 m/s), passed through; then the slice through the banana to the
                      board while drawing back the rest (0.06 m/s)

so the slice's share of the cut grows with the banana's thickness. Durations: 0.45 s + D / v
(v = 0.20 m/s through free space; :mod:`skillprior.sim.tasks.motion`); the demonstrator adds a
per-demo pace (±15 %) and ±8 % per segment.

Rules (task frame; ± 3 mm sd noise per component)::

    cut_prep  x = pos(o2.cut_region.x) − pos(o1.blade.x)
              y = pos(o2.cut_region.y) − pos(o1.blade.y)
              z = pos(o2.cut_region.z) + ½ len(o2.cut_region.z) − pos(o1.blade.z)
                  + ½ len(o1.blade.z) + 0.015
    cut       x = pos(o2.cut_region.x) − pos(o1.blade.x) − ½ len(o1.blade.x)
              y = pos(o2.cut_region.y) − pos(o1.blade.y)
              z = pos(o2.cut_region.z) − ½ len(o2.cut_region.z) − pos(o1.blade.z)
                  + ½ len(o1.blade.z) + 0.002                                  (± 2 mm sd)

``cut_prep`` is ready (:meth:`CutTask.prep_check`) when the blade's edge is −5 mm to 4 cm
above the cut region's top (the rule: 1.5 cm) and the blade's centre is over the cut region:
inside the cut region's box in x and y (the tolerance is that part's own extent: over the
banana's body elsewhere, or off to the side of the cut region, the cut would not go through the
cut region).

Success: during ``cut`` the blade's edge gets within 8 mm of the table while the blade is over
the cut region (their boxes overlap in x and y), and the blade slices: from the first sample at
which its edge is below the cut region's top to the skill's end, the blade draws back (along −x,
the knife's length) by at least :data:`~skillprior.sim.tasks.outcomes.MIN_STROKE_FRACTION` (half) of
the task's draw-back, i.e. by at least ¼ of the blade's length along x (a chop straight down, or
a cut that ends 5 cm further forward than the task's, fails).
In PhysX the knife and the banana do not collide (rigid bodies cannot be cut), the knife does
collide with the table, which stops the blade.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from skillprior.geometry import part_box, pose, rot, vec
from skillprior.sim.tasks.motion import (
    FINE_SPEED,
    Manner,
    hang,
    move_time,
    object_box,
)
from skillprior.sim.tasks.object_geometry import footprint_radius, place_pose
from skillprior.sim.tasks.object_sets import ObjectChoice, ObjectSet
from skillprior.sim.tasks.outcomes import MIN_STROKE_FRACTION, Band, Ref, Success, band_terms
from skillprior.sim.tasks.rollouts import Layout, Rollout, SkillContext, Waypoint, sample_free_spot
from skillprior.sim.tasks.rules import Goal, SkillRule, pos, size
from skillprior.sim.tasks.task import Task

PITCH = math.radians(45.0)
GRASP_ABOVE_HANDLE = 0.003
"""m: the tool frame above the handle's top. The PR2's fingertips reach 18.5 mm below the tool
frame with the gripper pitched 45° down, and the catalogue knife's handle is as low as its
blade (both 2 cm tall, from the edge up): held by the handle's middle the fingertips would hang
8.5 mm below the edge and cut into the table before the blade reaches it; held this high they
stay 5 mm above the edge, so the table stops the blade first."""
CLEARANCE = 0.015
ABOVE_CLEARANCE = 0.06  # cut_prep: the edge passes this far over the banana's top (nominal)
CONTACT_DRAW = 0.15  # cut: the part of the draw-back done before the edge touches the banana
CONTACT_NOISE = 0.002  # the board stops the blade: a smaller error on the way down

_CUT = "cut_region"
_CUT_LABEL = "middle"  # the catalogue part the cut region unites (affordance_parts below)
_ALIGN_Y = pos("o2", _CUT, "y") - pos("o1", "blade", "y")
_EDGE_TO_BOTTOM = pos("o2", _CUT, "z") - 0.5 * size("o2", _CUT, "z") \
    - pos("o1", "blade", "z") + 0.5 * size("o1", "blade", "z")

BANDS = MappingProxyType({
    "cut_prep": (Band("blade_above_cut_region", -0.005, 0.04),
                 Band("centre_outside_x", high=0.0), Band("centre_outside_y", high=0.0)),
    "cut": (Band("over_cut_region", 0.5, unit="flag"), Band("edge_above_table", high=0.008),
            Band("draw_back", Ref("draw_back_needed"))),
})
"""The checks' bands (:attr:`Task.bands`): what :meth:`CutTask.prep_check` and
:meth:`CutTask.success` judge with (cut_prep's term ``over_cut_region``: both centre bands)."""


class CutTask(Task):
    name = "cut"
    skills = ("cut_prep", "cut")
    object_sets = (
        ObjectSet(
            ObjectChoice("knife", "tool"),
            ObjectChoice("banana", "target"),
            ObjectChoice("mustard_bottle", "distractor"),
        ),
        ObjectSet(
            ObjectChoice("knife", "tool", {"length": 0.26, "handle_length": 0.10},
                         "long knife"),
            ObjectChoice("banana", "target", {"length": 0.16, "diameter": 0.032,
                                              "curvature": 0.028}, "small banana"),
            ObjectChoice("mustard_bottle", "distractor",
                         {"length": 0.075, "width": 0.046, "height": 0.15}, "small mustard"),
        ),
        ObjectSet(
            ObjectChoice("knife", "tool", {"length": 0.18, "handle_length": 0.08},
                         "short knife"),
            ObjectChoice("banana", "target", {"length": 0.22, "diameter": 0.040,
                                              "curvature": 0.040}, "large banana"),
            ObjectChoice("mustard_bottle", "distractor",
                         {"length": 0.10, "width": 0.062, "height": 0.22}, "tall mustard"),
        ),
    )
    affordance_parts = MappingProxyType({
        "o1": {"blade": ("blade",)},
        "o2": {_CUT: (_CUT_LABEL,)},
    })
    rules = MappingProxyType({
        "cut_prep": SkillRule(
            x=Goal(pos("o2", _CUT, "x") - pos("o1", "blade", "x")),
            y=Goal(_ALIGN_Y),
            z=Goal(pos("o2", _CUT, "z") + 0.5 * size("o2", _CUT, "z")
                   - pos("o1", "blade", "z") + 0.5 * size("o1", "blade", "z") + CLEARANCE),
        ),
        "cut": SkillRule(
            x=Goal(pos("o2", _CUT, "x") - pos("o1", "blade", "x")
                   - 0.5 * size("o1", "blade", "x")),
            y=Goal(_ALIGN_Y),
            z=Goal(_EDGE_TO_BOTTOM + 0.002, noise=CONTACT_NOISE),
        ),
    })
    contacts = MappingProxyType({"cut": frozenset({("o1", "o2")})})
    pass_through = frozenset({("o1", "o2")})  # in PhysX: rigid bodies cannot be cut
    bands = BANDS

    def sample_layout(self, geometry, rng):
        banana, other = geometry["o2"].model, geometry["o3"].model
        xy = np.array([rng.uniform(0.70, 0.78), rng.uniform(-0.16, 0.04)])
        yaw = math.pi / 2 + rng.uniform(-1, 1) * math.radians(15) + math.pi * rng.integers(2)
        T_banana = place_pose(banana, *xy, yaw, self.table_z)
        hand_p = self.hand_start(rng, (0.56, -0.22, 0.92))
        hand = pose(rot("y", PITCH), hand_p)
        handle = geometry["o1"].part_vertices("handle")
        centre = part_box(handle)[0]
        centre[2] = handle[:, 2].max() + GRASP_ABOVE_HANDLE
        # the knife level in the world (blade down, tip forward), the handle's middle (along x,
        # y) in the hand, its top GRASP_ABOVE_HANDLE below the tool frame
        T_knife = pose(None, hand_p + vec(rng.uniform(-0.01, 0.01), 0.0, 0.0) - centre)
        reach = (np.array([xy[0] - 0.15, xy[1]]), 0.12)  # where the knife comes down
        other_xy = sample_free_spot(
            rng, (0.55, 0.95), (-0.34, 0.35), footprint_radius(other),
            [(xy, footprint_radius(banana)), reach, (hand_p[:2], 0.08)], gap=0.04)
        T_other = place_pose(other, *other_xy, rng.uniform(-math.pi, math.pi), self.table_z)
        return Layout(hand=hand, grasp=np.linalg.inv(hand) @ T_knife,
                      poses={"o2": T_banana, "o3": T_other},
                      capture=self.capture_pose(geometry["o1"], rng))

    def waypoints(self, ctx: SkillContext, goal, rng):
        # see "Via points" in the module docstring
        m = Manner.draw(rng)
        start = ctx.hand[:3, 3]
        top = object_box(ctx, "o2")[1][2]  # the banana's top
        edge_below = hang(ctx)  # the blade's edge below the hand
        if ctx.skill == "cut_prep":
            above = vec(goal[0], goal[1],
                        max(top + edge_below + m.clearance(ABOVE_CLEARANCE), goal[2] + 0.01))
            above = above + m.nudge((1.0, 1.0, 0.5))
            return [Waypoint(above, move_time(start, above)),
                    Waypoint(goal, move_time(above, goal, FINE_SPEED), stop=True,
                             wobble=(1.0, 1.0, 0.5))]
        # the edge comes down onto the banana's top, drawing the knife back a little, then
        # slices through it to the board while drawing back the rest
        drop = float(np.clip(start[2] - edge_below - top, 0.0, 0.8 * (start[2] - goal[2])))
        touch = vec(start[0] + CONTACT_DRAW * (goal[0] - start[0]), goal[1], start[2] - drop)
        return [Waypoint(touch, move_time(start, touch, FINE_SPEED), wobble=(1.0, 0.3, 0.5)),
                Waypoint(goal, move_time(touch, goal, FINE_SPEED), stop=True,
                         wobble=(1.0, 0.3, 0.3))]

    def prep_check(self, skill: str, rollout: Rollout) -> Success:
        """cut_prep: the blade's edge −5 mm to 4 cm above the cut region's top (the rule:
        1.5 cm) and the blade's centre over the cut region (inside its box in x and y)."""
        if skill != "cut_prep":
            return super().prep_check(skill, rollout)
        g, T_knife, T_banana = rollout.geometry, rollout.poses["o1"][-1], rollout.poses["o2"][-1]
        c, e = g["o1"].part_box("blade", T_knife)
        rc, re = g["o2"].part_box(_CUT_LABEL, T_banana)
        clearance = float((c[2] - e[2] / 2) - (rc[2] + re[2] / 2))
        off = np.abs(c[:2] - rc[:2]) - re[:2] / 2  # < 0: the blade's centre inside the box
        held = band_terms(self.bands["cut_prep"], {
            "blade_above_cut_region": clearance, "centre_outside_x": float(off[0]),
            "centre_outside_y": float(off[1])})
        over = held["centre_outside_x"] and held["centre_outside_y"]
        return Success.of(
            {"blade_above_cut_region": held["blade_above_cut_region"], "over_cut_region": over},
            {"blade_above_cut_region": clearance, "over_cut_region": float(over),
             "centre_outside_x": float(off[0]), "centre_outside_y": float(off[1])})

    def success(self, rollout: Rollout) -> Success:
        s, e = rollout.segments["cut"]
        g = rollout.geometry
        rc, re = g["o2"].part_box(_CUT_LABEL, rollout.poses["o2"][s])
        r_lo, r_hi, r_top = rc - re / 2, rc + re / 2, float(rc[2] + re[2] / 2)
        best, over, xs, entered = np.inf, False, [], None
        for T in rollout.poses["o1"][s:e + 1]:
            c, ext = g["o1"].part_box("blade", T)
            lo, hi = c - ext / 2, c + ext / 2
            xs.append(float(c[0]))
            if entered is None and lo[2] < r_top:
                entered = len(xs) - 1  # the edge enters the cut region
            height = float(lo[2] - rollout.table_z)
            overlap = bool(np.all(lo[:2] <= r_hi[:2]) and np.all(hi[:2] >= r_lo[:2]))
            if overlap and height < best:
                best, over = height, True
        draw = 0.0 if entered is None else xs[entered] - xs[-1]
        need = MIN_STROKE_FRACTION * 0.5 * float(g["o1"].part_box("blade",
                                                                   rollout.poses["o1"][s])[1][0])
        details = {"edge_above_table": float(best), "over_cut_region": float(over),
                   "draw_back": float(draw), "draw_back_needed": need}
        return Success.of(band_terms(self.bands["cut"], details), details)

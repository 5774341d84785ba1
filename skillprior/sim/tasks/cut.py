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

Success: during ``cut`` the blade's edge gets within 8 mm of the table while the blade is over
the banana's body (their boxes overlap in x and y).
In PhysX the knife and the banana do not collide (rigid bodies cannot be cut), the knife does
collide with the table, which stops the blade.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from skillprior.sim.tasks.base import (
    Goal,
    Layout,
    ObjectChoice,
    ObjectSet,
    Rollout,
    SkillContext,
    SkillRule,
    Success,
    Task,
    Waypoint,
    footprint_radius,
    place_pose,
    pos,
    pose,
    rot,
    sample_free_spot,
    size,
    vec,
)
from skillprior.sim.tasks.motion import (
    FINE_SPEED,
    Manner,
    hang,
    move_time,
    object_box,
)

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
_ALIGN_Y = pos("o2", _CUT, "y") - pos("o1", "blade", "y")
_EDGE_TO_BOTTOM = pos("o2", _CUT, "z") - 0.5 * size("o2", _CUT, "z") \
    - pos("o1", "blade", "z") + 0.5 * size("o1", "blade", "z")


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
        "o2": {_CUT: ("middle",)},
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

    def sample_layout(self, geometry, rng):
        banana, other = geometry["o2"].model, geometry["o3"].model
        xy = np.array([rng.uniform(0.70, 0.78), rng.uniform(-0.16, 0.04)])
        yaw = math.pi / 2 + rng.uniform(-1, 1) * math.radians(15) + math.pi * rng.integers(2)
        T_banana = place_pose(banana, *xy, yaw, self.table_z)
        hand_p = self.hand_start(rng, (0.56, -0.22, 0.92))
        hand = pose(rot("y", PITCH), hand_p)
        handle = geometry["o1"].part_vertices("handle")
        centre = 0.5 * (handle.min(axis=0) + handle.max(axis=0))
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
        """cut_prep: the blade over the banana (boxes overlap in x-y) and −5 mm to 4 cm above
        its top (the rule: 1.5 cm)."""
        if skill != "cut_prep":
            return super().prep_check(skill, rollout)
        g, T_knife, T_banana = rollout.geometry, rollout.poses["o1"][-1], rollout.poses["o2"][-1]
        c, e = g["o1"].part_box("blade", T_knife)
        bc, be = g["o2"].part_box("body", T_banana)
        clearance = float((c[2] - e[2] / 2) - (bc[2] + be[2] / 2))
        over = bool(np.all(c[:2] - e[:2] / 2 <= bc[:2] + be[:2] / 2)
                    and np.all(c[:2] + e[:2] / 2 >= bc[:2] - be[:2] / 2))
        ok = over and -0.005 <= clearance <= 0.04
        return Success(ok, {"blade_above_banana": clearance, "over_banana": float(over)})

    def success(self, rollout: Rollout) -> Success:
        s, e = rollout.segments["cut"]
        g = rollout.geometry
        banana_c, banana_e = g["o2"].part_box("body", rollout.poses["o2"][s])
        b_lo, b_hi = banana_c - banana_e / 2, banana_c + banana_e / 2
        best, over = np.inf, False
        for T in rollout.poses["o1"][s:e + 1]:
            c, ext = g["o1"].part_box("blade", T)
            lo, hi = c - ext / 2, c + ext / 2
            height = float(lo[2] - rollout.table_z)
            overlap = bool(np.all(lo[:2] <= b_hi[:2]) and np.all(hi[:2] >= b_lo[:2]))
            if overlap and height < best:
                best, over = height, True
        ok = over and best <= 0.008
        return Success(ok, {"edge_above_table": float(best), "over_banana": float(over)})

"""wipe: wipe the top of a board or block with a sponge (``wipe_prep``, then ``wipe``).

Objects (o1 held sponge, o2 wiped surface, o3 distractor)
---------------------------------------------------------
===  ==============================  =====================================  ===========
set  o1 (tool)                       o2 (surface)                           o3
===  ==============================  =====================================  ===========
0    sponge (11.4 × 7.2 × 1.4 cm)    cutting_board (30 × 20 × 1.5 cm)       large_can
1    thick sponge (10 × 6.5 × 2 cm)  wooden_block (20 × 8.5 × 8.5 cm)       small_can
2    flat sponge (13 × 8 × 1.2 cm)   tray (26 × 18 × 4 cm board)            tuna_can
===  ==============================  =====================================  ===========

Parts (task parts: the whole object first, then its affordance parts; catalogue labels in
brackets): o1 whole, wiping_face [bottom]; o2 whole, wiped_surface [top]; o3 whole (a
distractor). 5 parts, M = 6 · 5 = 30 features per component; 16 of the 2 · 90 (feature,
component) pairs are relevant.

The demonstration
-----------------
The hand holds the sponge level by its top (gripper pitched 45° down; a few mm of variation).
``wipe_prep`` brings the sponge from above onto the surface at its near end (the sponge's near
edge 1 cm inside the surface's near edge, on the surface's centre line); ``wipe`` scrubs it
along +x in contact to the far end (1 cm short of the far edge): a sweep as long as the
surface, less the sponge. The surface does not move.

Via points (from the objects' exact boxes at the skill's start; the last way point is the goal)::

    wipe_prep  above = (goal x, goal y, surface top + sponge below hand + c),
                       c = 4 cm × U(0.8, 1.2) (+ a bounded nudge), passed through (0.20 m/s);
                       then down onto the surface (0.06 m/s)
    wipe       fwd   = start + 0.6 (goal − start) along x (at the goal's y and z), stop
               back  = fwd − 0.3 × the sponge's length along x, stop
               goal  (each stroke at 0.10 m/s, pressed on the surface)

so the strokes scale with the surface's free length and the sponge's size. Durations: 0.45 s +
D / v (:mod:`skillprior.sim.tasks.motion`); the demonstrator adds a per-demo pace (±15 %) and
±8 % per segment.

Rules (task frame; ± 3 mm sd noise per component, ± 2 mm in z)::

    wipe_prep  x = pos(o2.wiped_surface.x) − ½ len(o2.wiped_surface.x)
                   + ½ len(o1.wiping_face.x) − pos(o1.wiping_face.x) + 0.01
               y = pos(o2.wiped_surface.y) − pos(o1.wiping_face.y)
               z = pos(o2.wiped_surface.z) − pos(o1.wiping_face.z) − 0.001
    wipe       x = pos(o2.wiped_surface.x) + ½ len(o2.wiped_surface.x)
                   − ½ len(o1.wiping_face.x) − pos(o1.wiping_face.x) − 0.01
               y = pos(o2.wiped_surface.y) − pos(o1.wiping_face.y)
               z = pos(o2.wiped_surface.z) − pos(o1.wiping_face.z) − 0.001

``wipe_prep`` is ready (:meth:`WipeTask.prep_check`) when the sponge's bottom is on the surface
(−8 to +10 mm, the wipe's own band), its centre over it, and it is at the surface's near end:
its wiping face's near (−x) edge ends less than
:data:`~skillprior.sim.tasks.outcomes.POSITION_TOLERANCE` (2 cm) from where the task puts it
(``MARGIN``, 1 cm, inside the surface's near edge), so that the wipe after it can cover the
surface.

Success: all through ``wipe`` the sponge's bottom stays within [−8, +10] mm of the surface's top
and its centre over the surface, it travels at least
:data:`~skillprior.sim.tasks.outcomes.MIN_STROKE_FRACTION` (half) of the free length, and the
stroke covers the surface from end to end: the face's near edge at the wipe's start and its far
(+x) edge at the end are each less than ``POSITION_TOLERANCE`` (2 cm) from ``MARGIN`` inside
the surface's near and far edge (a stroke that stops short, or runs off the far end, fails).
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from skillprior.geometry import pose, rot, vec
from skillprior.sim.tasks.motion import (
    FINE_SPEED,
    PUSH_SPEED,
    Manner,
    hang,
    move_time,
    object_box,
)
from skillprior.sim.tasks.object_geometry import footprint_radius, place_pose
from skillprior.sim.tasks.object_sets import ObjectChoice, ObjectSet
from skillprior.sim.tasks.outcomes import (
    MIN_STROKE_FRACTION,
    POSITION_TOLERANCE,
    Band,
    Ref,
    Success,
    band_terms,
)
from skillprior.sim.tasks.rollouts import Layout, Rollout, SkillContext, Waypoint, sample_free_spot
from skillprior.sim.tasks.rules import Goal, SkillRule, pos, size
from skillprior.sim.tasks.task import Task

PITCH = math.radians(45.0)
MARGIN = 0.01
PRESS = 0.001
ABOVE_CLEARANCE = 0.04  # wipe_prep: the sponge over the surface's top before it comes down
FORWARD_FRACTION = 0.6  # wipe: the first stroke covers this part of the way to the far end
BACK_FRACTION = 0.3  # ... then the sponge goes back by this part of its own length
CONTACT_NOISE = 0.002  # the surface stops the sponge: a smaller error in z

_FACE, _SURFACE = "wiping_face", "wiped_surface"
_ALIGN_Y = pos("o2", _SURFACE, "y") - pos("o1", _FACE, "y")
_CONTACT_Z = pos("o2", _SURFACE, "z") - pos("o1", _FACE, "z") - PRESS
_SPONGE_X = 0.5 * size("o1", _FACE, "x") - pos("o1", _FACE, "x")


MIN_CONTACT_FRACTION = 0.9
"""In PhysX: the share of the wipe's control steps in which the sponge must touch the surface
(a lift-off of up to a tenth of the stroke is tolerated)."""

HEIGHT_BAND = (-0.008, 0.010)
"""m: the sponge's bottom below / above the surface's top (wipe_prep at its end, wipe over the
stroke)."""
_AT_EDGE = {"centre": MARGIN, "tol": POSITION_TOLERANCE, "strict": True}
BANDS = MappingProxyType({
    "wipe_prep": (Band("height_above_surface", *HEIGHT_BAND),
                  Band("over_surface", 0.5, unit="flag"),
                  Band("near_edge_inside", **_AT_EDGE)),
    "wipe": (Band("min_height", HEIGHT_BAND[0]), Band("max_height", high=HEIGHT_BAND[1]),
             Band("inside", 0.5, unit="flag"),
             Band("travel", Ref("free_length", MIN_STROKE_FRACTION)),
             Band("near_edge_at_start", **_AT_EDGE), Band("far_edge_at_end", **_AT_EDGE),
             Band("contact_fraction", MIN_CONTACT_FRACTION, unit="fraction")),
})
"""The checks' bands (:attr:`Task.bands`): what :meth:`WipeTask.prep_check` and
:meth:`WipeTask.success` judge with."""

class WipeTask(Task):
    name = "wipe"
    skills = ("wipe_prep", "wipe")
    object_sets = (
        ObjectSet(
            ObjectChoice("sponge", "tool"),
            ObjectChoice("cutting_board", "target"),
            ObjectChoice("large_can", "distractor"),
        ),
        ObjectSet(
            ObjectChoice("sponge", "tool", {"length": 0.10, "width": 0.065, "height": 0.02},
                         "thick sponge"),
            ObjectChoice("wooden_block", "target"),
            ObjectChoice("small_can", "distractor"),
        ),
        ObjectSet(
            ObjectChoice("sponge", "tool", {"length": 0.13, "width": 0.08, "height": 0.012},
                         "flat sponge"),
            ObjectChoice("cutting_board", "target",
                         {"length": 0.26, "width": 0.18, "height": 0.04}, "tray"),
            ObjectChoice("tuna_can", "distractor"),
        ),
    )
    affordance_parts = MappingProxyType({
        "o1": {_FACE: ("bottom",)},
        "o2": {_SURFACE: ("top",)},
    })
    rules = MappingProxyType({
        "wipe_prep": SkillRule(
            x=Goal(pos("o2", _SURFACE, "x") - 0.5 * size("o2", _SURFACE, "x") + _SPONGE_X
                   + MARGIN),
            y=Goal(_ALIGN_Y),
            z=Goal(_CONTACT_Z, noise=CONTACT_NOISE),
        ),
        "wipe": SkillRule(
            x=Goal(pos("o2", _SURFACE, "x") + 0.5 * size("o2", _SURFACE, "x")
                   - size("o1", _FACE, "x") + _SPONGE_X - MARGIN),
            y=Goal(_ALIGN_Y),
            z=Goal(_CONTACT_Z, noise=CONTACT_NOISE),
        ),
    })
    contacts = MappingProxyType({"wipe_prep": frozenset({("o1", "o2")}),
                                 "wipe": frozenset({("o1", "o2")})})
    bands = BANDS

    def sample_layout(self, geometry, rng):
        sponge, surface, other = (geometry[s].model for s in ("o1", "o2", "o3"))
        length = float(surface.extents[0])
        x_lo, x_hi = 0.49 + length / 2, 0.86 - length / 2
        xy = np.array([rng.uniform(x_lo, max(x_lo, x_hi)), rng.uniform(-0.20, 0.04)])
        T_surface = place_pose(surface, *xy, rng.uniform(-1, 1) * math.radians(6),
                               self.table_z)
        hand_p = self.hand_start(rng, (0.56, -0.24, 0.92))
        hand = pose(rot("y", PITCH), hand_p)
        thick = float(sponge.extents[2])
        T_sponge = pose(rot("z", rng.uniform(-1, 1) * math.radians(3)),
                        hand_p + vec(rng.uniform(-0.005, 0.005), rng.uniform(-0.004, 0.004),
                                  -thick - rng.uniform(0.004, 0.008)))
        other_xy = sample_free_spot(
            rng, (0.55, 0.95), (-0.34, 0.35), footprint_radius(other),
            [(xy, footprint_radius(surface)), (hand_p[:2], 0.07)], gap=0.05)
        T_other = place_pose(other, *other_xy, rng.uniform(-math.pi, math.pi), self.table_z)
        return Layout(hand=hand, grasp=np.linalg.inv(hand) @ T_sponge,
                      poses={"o2": T_surface, "o3": T_other},
                      capture=self.capture_pose(geometry["o1"], rng))

    def waypoints(self, ctx: SkillContext, goal, rng):
        # see "Via points" in the module docstring
        m = Manner.draw(rng)
        start = ctx.hand[:3, 3]
        if ctx.skill == "wipe_prep":
            top = object_box(ctx, "o2")[1][2]  # the surface's top
            above = vec(goal[0], goal[1],
                        max(top + hang(ctx) + m.clearance(ABOVE_CLEARANCE), goal[2] + 0.015))
            above = above + m.nudge((1.0, 1.0, 0.5))
            return [Waypoint(above, move_time(start, above)),
                    Waypoint(goal, move_time(above, goal, FINE_SPEED), stop=True,
                             wobble=(1.0, 1.0, 0.3))]
        # a scrub: forward over most of the stroke, back by a part of the sponge's length,
        # then on to the far end (the sponge stays pressed on the surface)
        lo, hi = object_box(ctx, "o1")
        sponge = hi[0] - lo[0]
        fwd = vec(start[0] + FORWARD_FRACTION * (goal[0] - start[0]), goal[1], goal[2])
        back = fwd - vec(BACK_FRACTION * sponge, 0.0, 0.0)
        stroke = (0.5, 1.5, 0.0)
        return [Waypoint(fwd, move_time(start, fwd, PUSH_SPEED), stop=True, wobble=stroke),
                Waypoint(back, move_time(fwd, back, PUSH_SPEED), stop=True, wobble=stroke),
                Waypoint(goal, move_time(back, goal, PUSH_SPEED), stop=True, wobble=stroke)]

    def prep_check(self, skill: str, rollout: Rollout) -> Success:
        """wipe_prep: the sponge's bottom on the surface (−8 to +10 mm, the wipe's own band),
        its centre over it, and its face's near edge within 2 cm of ``MARGIN`` inside the
        surface's near edge (see the module docstring)."""
        if skill != "wipe_prep":
            return super().prep_check(skill, rollout)
        g, T_sponge, T_surface = rollout.geometry, rollout.poses["o1"][-1], rollout.poses["o2"][-1]
        tc, te = g["o2"].part_box("top", T_surface)
        height = float(g["o1"].bounds(T_sponge)[0][2] - (tc[2] + te[2] / 2))
        c, fe = g["o1"].part_box("bottom", T_sponge)
        inside = bool(np.all(np.abs(c[:2] - tc[:2]) <= te[:2] / 2))
        near = float((c[0] - fe[0] / 2) - (tc[0] - te[0] / 2))  # the face's near edge inside
        details = {"height_above_surface": height, "over_surface": float(inside),
                   "near_edge_inside": near}
        return Success.of(band_terms(self.bands["wipe_prep"], details), details)

    def success(self, rollout: Rollout) -> Success:
        s, e = rollout.segments["wipe"]
        g = rollout.geometry
        top_c, top_e = g["o2"].part_box("top", rollout.poses["o2"][s])
        top_z = top_c[2] + top_e[2] / 2
        lo_xy, hi_xy = top_c[:2] - top_e[:2] / 2, top_c[:2] + top_e[:2] / 2
        heights, inside, faces = [], True, []
        for T in rollout.poses["o1"][s:e + 1]:
            c, fe = g["o1"].part_box("bottom", T)
            heights.append(float(g["o1"].bounds(T)[0][2] - top_z))
            inside &= bool(np.all(c[:2] >= lo_xy) and np.all(c[:2] <= hi_xy))
            faces.append((float(c[0] - fe[0] / 2), float(c[0]), float(c[0] + fe[0] / 2)))
        travel = faces[-1][1] - faces[0][1]
        free = float(top_e[0] - g["o1"].model.extents[0])
        near = faces[0][0] - float(lo_xy[0])  # the face's near edge inside, at the start
        far = float(hi_xy[0]) - faces[-1][2]  # its far edge inside the far edge, at the end
        details = {"min_height": min(heights), "max_height": max(heights), "travel": travel,
                   "free_length": free, "inside": float(inside), "near_edge_at_start": near,
                   "far_edge_at_end": far}
        if rollout.touching is not None:  # in PhysX: the face in contact over the stroke
            details["contact_fraction"] = float(
                rollout.touching[frozenset(("o1", "o2"))][s:e + 1].mean())
        return Success.of(band_terms(self.bands["wipe"], details), details)

"""pour: empty a bottle into a bowl (one skill, ``pour``).

Objects (o1 held bottle, o2 container, o3 distractor)
-----------------------------------------------------
===  ==================================  =============================  =================
set  o1 (grasped)                        o2 (container)                 o3 (distractor)
===  ==================================  =============================  =================
0    bottle (6.5 × 20.5 cm)              bowl (15.9 cm)                 spatula
1    large bottle (7.5 × 24 cm)          wide bowl (18 × 6.5 cm)        knife
2    small bottle (5.5 × 17 cm)          small bowl (14 × 4.5 cm)       short knife (18 cm)
===  ==================================  =============================  =================

Parts (task parts: the whole object first, then its affordance parts; catalogue labels in
brackets): o1 whole, opening [opening: the mouth]; o2 whole, opening [outer_lip, rim,
inner_lip: the bowl's rim with the top 1.5 cm of its outer and inner wall]; o3 whole (a
distractor). 5 parts, M = 6 · 5 = 30 features per component; 10 of the 90 (feature, component)
pairs are relevant.

The demonstration
-----------------
The hand holds the bottle upright by its body (tool x forward; grasp height 40-50 % of the
bottle's, a few mm off-axis). It lifts the bottle next to the bowl (the tilt start, below),
then turns it by θ = −135° about the
x axis (the wrist rolls; the mouth turns towards +y and 45° down: an emptying pour) while
lowering it, so that the bottle's opening ends close to the container's rim, as the paper's
pours were "performed close to the container's rim": 2 cm inside the bowl's opening on its near
(−y) side, on the opening's centre line (x), and 1.5 cm above the rim. The lower edge of the
mouth then passes about a centimetre from the rim (the paper's interaction distance is 2 cm) and
the mouth's normal (0, 0.71, −0.71) opposes the rim's top (+z); the mouth's lowest point stays
about 5 mm above the rim, more than the goal noise's bound (7.5 mm) less the collision check's
slack (3 mm) below it.

With d the bottle opening's position relative to the hand (the features pos(o1.opening.·)) and
R = R_x(θ), the hand goal is ``goal = target − R d``: the y and z components depend on the
bottle's height (its opening's z position) — relevance across dimensions — and the target's y
on the bowl's size. Rule (task frame; ± 3 mm sd noise per component; cos θ = sin θ = −0.707)::

    pour  x = pos(o2.opening.x) − pos(o1.opening.x)
          y = pos(o2.opening.y) − ½ len(o2.opening.y) + 0.707 pos(o1.opening.y)
              − 0.707 pos(o1.opening.z) + 0.02
          z = pos(o2.opening.z) + ½ len(o2.opening.z) + 0.707 pos(o1.opening.y)
              + 0.707 pos(o1.opening.z) + 0.015

(pos(o2.opening.z) + ½ len(o2.opening.z) is the rim's height: the opening region's top.)

Via points (from the objects' exact boxes at the skill's start; the last way point is the goal)::

    tilt_start = (goal x, goal y, rim + bottle below hand + c), c = 3 cm × U(0.8, 1.2)
                 (+ a bounded nudge): the upright bottle's lowest point c over the bowl's rim
                 (its top), where the teacher stops and starts to tilt (0.20 m/s to get there)
    goal       = the tilted pose; turning 135° and lowering take 0.45 s + θ / 1.2 rad/s +
                 D / 0.06 m/s

so the tilt starts higher over a taller bowl and for a taller bottle. The demonstrator adds a
per-demo pace (±15 %) and ±8 % per segment (:mod:`skillprior.sim.tasks.motion`).

Success: the bottle is tilted more than 110° from upright, its opening's centre lies inside the
rim (in x-y, at least 5 mm inside the bowl opening's radius) and 0 to 6 cm above the rim. In
PhysX the bottle holds 30 spheres (r = 5 mm; a hollow shell of the bottle, which stays in the
hand) and the check is what they did: at least half of them end in the bowl (within the rim's
radius of its centre, between the bowl's bottom and 1 cm over the rim, after settling); the
geometric terms are still reported.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from skillprior.geometry import pose, rot, vec
from skillprior.sim.tasks.motion import (
    Manner,
    hang,
    move_time,
    object_box,
    turn_time,
)
from skillprior.sim.tasks.object_geometry import footprint_radius, place_pose
from skillprior.sim.tasks.object_sets import ObjectChoice, ObjectSet
from skillprior.sim.tasks.outcomes import Band, Ref, Success, band_terms
from skillprior.sim.tasks.rollouts import Layout, Rollout, SkillContext, Waypoint, sample_free_spot
from skillprior.sim.tasks.rules import Goal, SkillRule, pos, size
from skillprior.sim.tasks.task import Task

ANGLE = math.radians(-135.0)
ABOVE_RIM = 0.015  # the mouth's centre above the bowl opening's top (the rim)
INSET = 0.02  # ... and inside the rim on its near (-y) side
MIN_TILT_DEG = 110.0
MIN_POURED_SHARE = 0.5
"""In PhysX: the share of the bottle's spheres that must end in the bowl."""
TILT_CLEARANCE = 0.03  # the upright bottle's lowest point over the rim where the tilt starts
_R = rot("x", ANGLE)

BANDS = MappingProxyType({
    "pour": (Band("tilt_deg", MIN_TILT_DEG, unit="angle", strict=True),
             Band("mouth_offset", high=Ref("bowl_radius", offset=-0.005)),
             Band("mouth_above_rim", 0.0, 0.06),
             Band("share_in_bowl", MIN_POURED_SHARE, unit="fraction")),
})
"""The check's bands (:attr:`Task.bands`): what :meth:`PourTask.success` judges with (the first
three kinematically, ``share_in_bowl`` alone in PhysX)."""

_TARGET = {
    "x": pos("o2", "opening", "x"),
    "y": pos("o2", "opening", "y") - 0.5 * size("o2", "opening", "y") + INSET,
    "z": pos("o2", "opening", "z") + 0.5 * size("o2", "opening", "z") + ABOVE_RIM,
}


def _target_minus_rotated_opening(axis: int):
    """Component ``axis`` of target − R d, with d = pos(o1.opening.·)."""
    name = "xyz"[axis]
    expr = _TARGET[name]
    for b, other in enumerate("xyz"):
        if abs(_R[axis, b]) > 1e-9:
            expr = expr - float(np.round(_R[axis, b], 6)) * pos("o1", "opening", other)
    return expr


class PourTask(Task):
    name = "pour"
    skills = ("pour",)
    object_sets = (
        ObjectSet(
            ObjectChoice("bottle", "grasped"),
            ObjectChoice("bowl", "target"),
            ObjectChoice("spatula", "distractor"),
        ),
        ObjectSet(
            ObjectChoice("bottle", "grasped", {"diameter": 0.075, "height": 0.24,
                                               "neck_diameter": 0.030}, "large bottle"),
            ObjectChoice("bowl", "target", {"diameter": 0.18, "height": 0.065,
                                            "foot_diameter": 0.08}, "wide bowl"),
            ObjectChoice("knife", "distractor"),
        ),
        ObjectSet(
            ObjectChoice("bottle", "grasped", {"diameter": 0.055, "height": 0.17,
                                               "neck_diameter": 0.025}, "small bottle"),
            ObjectChoice("bowl", "target", {"diameter": 0.14, "height": 0.045,
                                            "foot_diameter": 0.065}, "small bowl"),
            ObjectChoice("knife", "distractor", {"length": 0.18, "handle_length": 0.08},
                         "short knife"),
        ),
    )
    affordance_parts = MappingProxyType({
        "o1": {"opening": ("opening",)},
        "o2": {"opening": ("outer_lip", "rim", "inner_lip")},
    })
    rules = MappingProxyType({
        "pour": SkillRule(
            x=Goal(_target_minus_rotated_opening(0)),
            y=Goal(_target_minus_rotated_opening(1)),
            z=Goal(_target_minus_rotated_opening(2)),
        )
    })

    particles = 30
    hollow = ("o1",)
    bands = BANDS

    def sample_layout(self, geometry, rng):
        bottle, bowl, other = (geometry[s].model for s in ("o1", "o2", "o3"))
        xy = np.array([rng.uniform(0.66, 0.78), rng.uniform(0.0, 0.15)])
        T_bowl = place_pose(bowl, *xy, rng.uniform(-math.pi, math.pi), self.table_z)
        hand_p = self.hand_start(rng, (0.56, -0.22, 0.92))
        hand = pose(None, hand_p)
        height = float(bottle.extents[2])
        T_bottle = pose(rot("z", rng.uniform(-math.pi, math.pi)),
                        hand_p + vec(rng.uniform(-0.004, 0.004), 0.0,
                                  -height * rng.uniform(0.40, 0.50)))
        hand_area = (np.array([xy[0], xy[1] - 0.14]), 0.08)  # where the hand pours from
        other_xy = sample_free_spot(
            rng, (0.55, 0.95), (-0.34, 0.35), footprint_radius(other),
            [(xy, footprint_radius(bowl)), hand_area, (hand_p[:2], 0.06)], gap=0.04)
        T_other = place_pose(other, *other_xy, rng.uniform(-math.pi, math.pi), self.table_z)
        return Layout(hand=hand, grasp=np.linalg.inv(hand) @ T_bottle,
                      poses={"o2": T_bowl, "o3": T_other},
                      capture=self.capture_pose(geometry["o1"], rng))

    def waypoints(self, ctx: SkillContext, goal, rng):
        # see "Via points" in the module docstring
        m = Manner.draw(rng)
        start = ctx.hand[:3, 3]
        rim = object_box(ctx, "o2")[1][2]  # the bowl's rim: the top of the bowl
        lift = max(rim + hang(ctx) + m.clearance(TILT_CLEARANCE), goal[2] + 0.02)
        tilt_start = vec(goal[0], goal[1], lift) + m.nudge((1.0, 0.5, 0.5))
        return [Waypoint(tilt_start, move_time(start, tilt_start), stop=True),
                Waypoint(goal, turn_time(ANGLE, float(np.linalg.norm(goal - tilt_start))),
                         rot=_R @ ctx.hand[:3, :3], stop=True)]

    def success(self, rollout: Rollout) -> Success:
        g = rollout.geometry
        T_bottle, T_bowl = rollout.poses["o1"][-1], rollout.poses["o2"][-1]
        axis = T_bottle[:3, :3] @ np.array([0.0, 0.0, 1.0])
        tilt = math.degrees(math.acos(np.clip(axis[2], -1.0, 1.0)))
        mouth, _ = g["o1"].part_box("opening", T_bottle)
        rim_c, rim_e = g["o2"].part_box("rim", T_bowl)
        off = float(np.linalg.norm(mouth[:2] - rim_c[:2]))
        radius = 0.25 * float(rim_e[0] + rim_e[1])
        above = float(mouth[2] - (rim_c[2] + rim_e[2] / 2))
        details = {"tilt_deg": tilt, "mouth_offset": off, "bowl_radius": radius,
                   "mouth_above_rim": above}
        terms = band_terms(self.bands["pour"], details,
                           only=("tilt_deg", "mouth_offset", "mouth_above_rim"))
        if rollout.particles is not None:  # in PhysX: where the poured spheres ended
            p = rollout.particles
            lo = g["o2"].bounds(T_bowl)[0]
            inside = ((np.linalg.norm(p[:, :2] - rim_c[:2], axis=1) <= radius)
                      & (p[:, 2] >= lo[2]) & (p[:, 2] <= rim_c[2] + rim_e[2] / 2 + 0.01))
            details.update({"particles_in_bowl": float(inside.sum()),
                            "particles": float(len(p)), "share_in_bowl": float(inside.mean())})
            terms = band_terms(self.bands["pour"], details, only=("share_in_bowl",))
        return Success.of(terms, details)

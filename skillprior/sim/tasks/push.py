"""push: push a wooden block forward with a screwdriver (``push_prep``, then ``push``).

Objects (o1 held tool, o2 pushed, o3 distractor)
------------------------------------------------
===  ==================================  ============================  ===========
set  o1 (tool)                           o2 (pushed)                   o3
===  ==================================  ============================  ===========
0    screwdriver                         wooden_block (20 × 8.5 cm)    large_can
1    long screwdriver (25 cm)            small block (14 × 7 × 7 cm)   small_can
2    stubby screwdriver (17 cm, thick)   tall block (16 × 10 × 10 cm)  tuna_can
===  ==================================  ============================  ===========

Parts (task parts: the whole object first, then its affordance parts; catalogue labels in
brackets): o1 whole, tip [tip]; o2 whole, pushed_side [side_xneg: the block's near face, the
one the tip pushes]; o3 whole (a distractor). 5 parts, M = 6 · 5 = 30 features per component;
12 of the 2 · 90 (feature, component) pairs are relevant.

The demonstration
-----------------
The hand holds the screwdriver by its handle, pointing forward and pitched 15° down (grasp
offset along the handle varies by ±1 cm). ``push_prep`` brings the tip from behind and above to
1 cm behind the centre of the block's near face (the pushed side, at the block's mid-height);
``push`` moves the tool forward by a random distance of about 0.6 block lengths (±3 cm: 0.6 of
the whole block's x extent), keeping the tip at the pushed side's y and height. The block
slides along +x when the tip reaches it (kinematically scripted: it stays just ahead of the
tip; the tip is 1 cm short at first, so the block moves the push distance less that gap).

Rules (task frame; ± 3 mm sd noise per component)::

    push_prep  x = pos(o2.pushed_side.x) − pos(o1.tip.x) − ½ len(o1.tip.x) − 0.01
               y = pos(o2.pushed_side.y) − pos(o1.tip.y)
               z = pos(o2.pushed_side.z) − pos(o1.tip.z)
    push       x = 0.6 len(o2.whole.x)                 (+ uniform ±3 cm: the random distance)
               y = pos(o2.pushed_side.y) − pos(o1.tip.y)
               z = pos(o2.pushed_side.z) − pos(o1.tip.z)

(The pushed side is a flat face, so its box centre is where the tip meets it.)
Success: the block moved 2 to 20 cm forward, as far as the teacher's pushes move it, and not
sideways (under 1 cm in y, 5 mm in z): its displacement along x is also within the push rule's
own bound (:attr:`Goal.bound`: the ±3 cm random distance plus 2.5 sd of the teacher's noise,
3.75 cm) of 0.6 × the block's length along x less the gap between the tip's front and the
block's near face, both at the push's start (the tool travels 0.6 L and closes that gap first;
a push 5 cm longer or shorter than the task's fails). In PhysX (no script: the block moves only by
contact and friction) the tool must also have touched it during ``push``.

Via points (from the block's exact box at the skill's start, length L and height H along x, z;
the last way point is the goal; m ~ U(0.8, 1.2) the teacher's margin, drawn per skill)::

    push_prep  behind  = goal + (−0.2 L m, 0, H/2 + 1.5 cm · m) (+ a ±4 mm nudge): the tip
                         comes down behind the block, level with its top edge
               goal                                          (0.20 m/s, then 0.06 m/s)
    push       contact = start + (1 cm + 0.2 L, ·, ·), at the goal's y and z: the tip closes
                         the gap and pushes the first fifth of the block's length slowly
                         (0.06 m/s), passed through
               goal    (pushing at 0.10 m/s)

Durations: a move of length D takes 0.45 s + D / v at the speed given (:mod:`skillprior.sim.
tasks.motion`); the demonstrator adds a per-demo pace (±15 %) and ±8 % per segment.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from skillprior.geometry import part_box, pose, rot, vec
from skillprior.names import WHOLE
from skillprior.sim.tasks.motion import (
    FINE_SPEED,
    PUSH_SPEED,
    Manner,
    move_time,
    object_box,
)
from skillprior.sim.tasks.object_geometry import footprint_radius, place_pose
from skillprior.sim.tasks.object_sets import ObjectChoice, ObjectSet
from skillprior.sim.tasks.outcomes import Band, Ref, Success, band_terms
from skillprior.sim.tasks.rollouts import Layout, Rollout, SkillContext, Waypoint, sample_free_spot
from skillprior.sim.tasks.rules import Goal, SkillRule, pos, size
from skillprior.sim.tasks.task import Task

PITCH = math.radians(15.0)
PUSH_FRACTION = 0.6
PUSH_SPREAD = 0.03
GAP = 0.01
APPROACH_FRACTION = 0.2  # push_prep: the tip comes down this many block lengths behind
TOP_CLEARANCE = 0.015  # ... and this much above the block's top (nominal)
CAREFUL_FRACTION = 0.2  # push: the first fifth of the block's length is pushed slowly

BANDS = MappingProxyType({
    "push_prep": (Band("gap_to_block", -0.003, 0.03), Band("lateral_inside", 0.005),
                  Band("above_block_bottom", 0.005), Band("below_block_top", 0.005)),
    "push": (Band("moved_x", 0.02, 0.20),
             Band("push_distance", quantity="moved_x", centre=Ref("push_nominal"),
                  tol=Ref("push_bound")),
             Band("moved_y", -0.01, 0.01, strict=True),
             Band("moved_z", -0.005, 0.005, strict=True),
             Band("tool_touched_block", 0.5, unit="flag")),
})
"""The checks' bands (:attr:`Task.bands`): what :meth:`PushTask.prep_check` and
:meth:`PushTask.success` judge with."""

_TIP_FRONT_X = pos("o2", "pushed_side", "x") - pos("o1", "tip", "x") \
    - 0.5 * size("o1", "tip", "x")
_ALIGN_Y = pos("o2", "pushed_side", "y") - pos("o1", "tip", "y")
_ALIGN_Z = pos("o2", "pushed_side", "z") - pos("o1", "tip", "z")


class PushTask(Task):
    name = "push"
    skills = ("push_prep", "push")
    object_sets = (
        ObjectSet(
            ObjectChoice("screwdriver", "tool"),
            ObjectChoice("wooden_block", "target"),
            ObjectChoice("large_can", "distractor"),
        ),
        ObjectSet(
            ObjectChoice("screwdriver", "tool", {"length": 0.25, "handle_length": 0.10},
                         "long screwdriver"),
            ObjectChoice("wooden_block", "target",
                         {"length": 0.14, "width": 0.07, "height": 0.07}, "small block"),
            ObjectChoice("small_can", "distractor"),
        ),
        ObjectSet(
            ObjectChoice("screwdriver", "tool",
                         {"length": 0.17, "handle_length": 0.085, "handle_diameter": 0.036},
                         "stubby screwdriver"),
            ObjectChoice("wooden_block", "target",
                         {"length": 0.16, "width": 0.10, "height": 0.10}, "tall block"),
            ObjectChoice("tuna_can", "distractor"),
        ),
    )
    affordance_parts = MappingProxyType({
        "o1": {"tip": ("tip",)},
        "o2": {"pushed_side": ("side_xneg",)},
    })
    rules = MappingProxyType({
        "push_prep": SkillRule(x=Goal(_TIP_FRONT_X - GAP), y=Goal(_ALIGN_Y), z=Goal(_ALIGN_Z)),
        "push": SkillRule(
            x=Goal(PUSH_FRACTION * size("o2", WHOLE, "x"), spread=PUSH_SPREAD),
            y=Goal(_ALIGN_Y),
            z=Goal(_ALIGN_Z),
        ),
    })
    contacts = MappingProxyType({"push": frozenset({("o1", "o2")})})
    bands = BANDS

    def sample_layout(self, geometry, rng):
        block, other = geometry["o2"].model, geometry["o3"].model
        near = rng.uniform(0.74, 0.80)  # the block's near side (x)
        block_xy = np.array([near + float(block.extents[0]) / 2, rng.uniform(-0.22, 0.02)])
        T_block = place_pose(block, *block_xy, rng.uniform(-1, 1) * math.radians(8),
                             self.table_z)
        hand_p = self.hand_start(rng, (0.54, block_xy[1] - 0.04, 0.88), (0.015, 0.04, 0.03))
        hand = pose(rot("y", PITCH), hand_p)
        # the handle's centre between the fingers, shifted along the handle by up to ±1 cm
        g = geometry["o1"]
        handle = g.part_vertices("handle")
        centre = part_box(handle)[0]
        along = rng.uniform(-0.01, 0.01)
        T_tool = hand @ pose(None, [along, 0.0, 0.0]) @ pose(None, -centre)
        # keep the distractor off the push path (ahead of the block, behind it)
        path = [(block_xy + vec(0.12, 0.0), footprint_radius(block)),
                (block_xy, footprint_radius(block)), (block_xy - vec(0.18, 0.0), 0.08)]
        other_xy = sample_free_spot(rng, (0.55, 0.95), (-0.34, 0.35), footprint_radius(other),
                                    path, gap=0.04)
        T_other = place_pose(other, *other_xy, rng.uniform(-math.pi, math.pi), self.table_z)
        return Layout(hand=hand, grasp=np.linalg.inv(hand) @ T_tool,
                      poses={"o2": T_block, "o3": T_other},
                      capture=self.capture_pose(g, rng))

    def waypoints(self, ctx: SkillContext, goal, rng):
        # see "Via points" in the module docstring
        m = Manner.draw(rng)
        start = ctx.hand[:3, 3]
        lo, hi = object_box(ctx, "o2")  # the block
        length, height = hi[0] - lo[0], hi[2] - lo[2]
        if ctx.skill == "push_prep":
            # the tip comes down behind the block, level with its top edge (plus a margin),
            # a fifth of the block's length behind where it stops
            behind = goal + vec(-m.margin * APPROACH_FRACTION * length, 0.0,
                                0.5 * height + m.clearance(TOP_CLEARANCE)) + m.nudge()
            return [Waypoint(behind, move_time(start, behind)),
                    Waypoint(goal, move_time(behind, goal, FINE_SPEED), stop=True)]
        # the stroke: the tip closes the gap and pushes the first fifth of the block's length
        # carefully (aligned with the pushed side by then), then pushes on to the goal
        careful = min(GAP + CAREFUL_FRACTION * length, goal[0] - start[0] - 0.005)
        contact = vec(start[0] + careful, goal[1], goal[2])
        return [Waypoint(contact, move_time(start, contact, FINE_SPEED), wobble=(1.0, 0.5, 0.5)),
                Waypoint(goal, move_time(contact, goal, PUSH_SPEED), stop=True,
                         wobble=(1.0, 0.5, 0.5))]

    def move_objects(self, ctx: SkillContext, hand):
        out = super().move_objects(ctx, hand)
        if ctx.skill != "push":
            return out
        g_tool, g_block = ctx.geometry["o1"], ctx.geometry["o2"]
        tip = g_tool.part_vertices("tip")
        tip_front = np.array([tip[:, 0].max(), *part_box(tip)[0][1:]])
        front = np.einsum("nij,j->ni", out["o1"][:, :3, :3], tip_front) + out["o1"][:, :3, 3]
        B0 = ctx.poses["o2"]
        lo, hi = g_block.vertices.min(axis=0), g_block.vertices.max(axis=0)
        d = B0[:3, :3].T @ np.array([1.0, 0.0, 0.0])  # world +x in the block's frame
        shift, shifts = 0.0, []
        for p in front:
            q = B0[:3, :3].T @ (p - B0[:3, 3] - [shift, 0.0, 0.0])
            if np.all(q > lo) and np.all(q < hi):  # the tip is inside: push the block out
                exits = [((q[i] - lo[i]) / d[i]) if d[i] > 1e-9 else
                         ((q[i] - hi[i]) / d[i]) if d[i] < -1e-9 else np.inf
                         for i in range(3)]
                shift += max(0.0, min(e for e in exits if e >= 0))
            shifts.append(shift)
        blocks = np.repeat(B0[None], len(hand), axis=0)
        blocks[:, 0, 3] += np.asarray(shifts)
        out["o2"] = blocks
        return out

    def prep_check(self, skill: str, rollout: Rollout) -> Success:
        """push_prep: the tool's tip behind the block's near face (−3 mm to 3 cm; the rule
        says 1 cm), within its face (5 mm margins)."""
        if skill != "push_prep":
            return super().prep_check(skill, rollout)
        g, T_block = rollout.geometry, rollout.poses["o2"][-1]
        p = _tip_front(rollout, -1)
        lo, hi = g["o2"].bounds(T_block)
        gap = float(lo[0] - p[0])
        side = float(abs(p[1] - 0.5 * (lo[1] + hi[1])) - 0.5 * (hi[1] - lo[1]))  # < 0: inside
        low, high = float(p[2] - lo[2]), float(hi[2] - p[2])
        details = {"gap_to_block": gap, "lateral_inside": -side, "above_block_bottom": low,
                   "below_block_top": high}
        return Success.of(band_terms(self.bands["push_prep"], details), details)

    def success(self, rollout: Rollout) -> Success:
        s, e = rollout.segments["push"]
        start, end = rollout.poses["o2"][0], rollout.poses["o2"][-1]
        moved = end[:3, 3] - start[:3, 3]
        lo, hi = rollout.geometry["o2"].bounds(rollout.poses["o2"][s])
        gap = float(lo[0] - _tip_front(rollout, s)[0])  # the tip behind the near face
        nominal = PUSH_FRACTION * float(hi[0] - lo[0]) - gap  # how far the rule's push moves it
        bound = self.rules["push"].x.bound
        details = {"moved_x": float(moved[0]), "moved_y": float(moved[1]),
                   "moved_z": float(moved[2]), "push_nominal": nominal, "push_bound": bound,
                   "gap_at_start": gap}
        if rollout.touching is not None:  # in PhysX the block moves only if the tool touches it
            details["tool_touched_block"] = float(
                bool(rollout.touching[frozenset(("o1", "o2"))][s:e + 1].any()))
        return Success.of(band_terms(self.bands["push"], details), details)


def _tip_front(rollout: Rollout, i: int) -> np.ndarray:
    """(3,) the tool tip's front (its most forward point along the tool's x, centred on the tip's
    box in y and z) in base_link at sample ``i``."""
    tip = rollout.geometry["o1"].part_vertices("tip")
    front = np.array([tip[:, 0].max(), *part_box(tip)[0][1:]])
    T = rollout.poses["o1"][i]
    return T[:3, :3] @ front + T[:3, 3]

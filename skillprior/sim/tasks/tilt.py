"""tilt: tip a box over its bottom edge onto the adjacent side (one skill, ``tilt``).

Objects (o1 the box, held at its top edge; o2, o3 distractors)
--------------------------------------------------------------
===  ==============================  ===========================  ===========
set  o1 (grasped box)                o2 (distractor)              o3
===  ==============================  ===========================  ===========
0    box (20 × 12 × 8 cm)            mustard_bottle               large_can
1    cracker_box (upright, 21 cm)    small mustard (15 cm)        small_can
2    sugar_box (upright, 17.5 cm)    tall mustard (22 cm)         tuna_can
===  ==============================  ===========================  ===========

Parts (task parts: the whole object first, then its affordance parts; catalogue labels in
brackets): o1 whole, support_side [side_yneg: the face the box comes to rest on]; o2 whole;
o3 whole (distractors). 4 parts, M = 6 · 4 = 24 features per component; 6 of the 72
(feature, component) pairs are relevant. (The box's bottom is where the whole box's box ends
below: pos(o1.whole.z) − ½ len(o1.whole.z); the demonstration reveals the supporting side, on
which the box lands, not the bottom it rested on from the start.)

The demonstration
-----------------
The box stands square to the robot (yaw 0: the teacher lines it up; the rule below is exact
only then). The hand starts holding the box's top edge on its +y side near the box's near end
(tool x forward, turned 30° towards −y, the side the box tips to: :data:`GRASP_YAW`; a few mm
of variation), and turns it by 90° about the x axis through the box's
bottom edge on its −y side: the box ends lying on its former ``side_yneg`` face (the supporting
surface at the end, Fig. 5e of the paper). The box moves rigidly with the hand; the hand moves
on the arc about that edge (min-jerk in the angle), drifting to the noisy goal.

Turning the grasp point (a, b) = (y_h − y_edge, z_h − z_table) by 90° gives (−b, a), so the
y component depends on z positions and the z component on a y position (relevance across
dimensions). Rule (task frame; ± 3 mm sd noise per component, ± 2 mm in z)::

    tilt  x = 0
          y = pos(o1.support_side.y) + pos(o1.whole.z) − ½ len(o1.whole.z)
          z = pos(o1.whole.z) − ½ len(o1.whole.z) − pos(o1.support_side.y)

Via points: none; the hand moves on the arc about the box's edge on its −y side at its bottom
(from the box's exact box at the start), for 0.45 s + arc length / 0.10 m/s (a taller box, held
further from the edge, turns for longer; :mod:`skillprior.sim.tasks.motion`).

Success: the former ``side_yneg`` face (the supporting side) points down (within 15°), the
box's lowest point is within [−5, +15] mm of the table, and the box turned about its bottom edge:
that edge's midpoint on the −y side (from the box's exact box at the skill's start, where it
stands square) ends less than :data:`~skillprior.sim.tasks.outcomes.POSITION_TOLERANCE` (2 cm)
from where it started, in x-y (a tilt that also slides or carries the box along the table, the
paper's "horizontal shifts of the boxes", fails). In PhysX the box turns by its contact with the
table, the hand lets go at the end and the box must stay on its side after settling.

The kinematic replay (``execution.physics=false``, :meth:`TiltTask.replay_objects`): the table
holds the box up. An executed skill's hand need not follow the teacher's arc (the rules'
ground truth moves it along a straight DMP path while it turns), so the box, rigid in the hand,
would swing its lower edge up to 5 cm into the table top. In PhysX it does not (ground truth,
3 scenes: the grasp held within 1.4° and 0.1 mm, the box's lowest point never 0.05 mm below
the table: the PD-driven arm gives way to the table's push); the replay models that push as a
vertical lift of the box by its depth below the table, sample by sample (the hand's path and
the box's turn unchanged). The demonstrator records
:meth:`~skillprior.sim.tasks.task.Task.move_objects`
(the rigid hand-held box) as before.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from skillprior.geometry import pose, rot, vec
from skillprior.names import WHOLE
from skillprior.sim.tasks.motion import (
    PUSH_SPEED,
    REACTION,
    object_box,
)
from skillprior.sim.tasks.object_geometry import footprint_radius, place_pose
from skillprior.sim.tasks.object_sets import ObjectChoice, ObjectSet
from skillprior.sim.tasks.outcomes import POSITION_TOLERANCE, Band, Success, band_terms
from skillprior.sim.tasks.rollouts import Layout, Rollout, SkillContext, Waypoint, sample_free_spot
from skillprior.sim.tasks.rules import ZERO, Goal, SkillRule, pos, size
from skillprior.sim.tasks.task import Task

ANGLE = math.pi / 2
GRASP_YAW = math.radians(-30.0)
"""The gripper's yaw at the grasp. Turned by 90° about x with the box, a gripper pointing
straight forward would end level with the forearm behind it at the tipped box's height (4.5 cm
for the sugar box), i.e. on the table; turned 30° towards −y it ends pointing 30° down, the wrist
18 cm · sin 30° = 9 cm above the grasp point, clear of the table (and every start pose of the
three boxes stays within the right arm's reach)."""
CONTACT_NOISE = 0.002  # the box lands on the table: a smaller error in z
_BOTTOM_Z = pos("o1", WHOLE, "z") - 0.5 * size("o1", WHOLE, "z")  # the box's bottom face

BANDS = MappingProxyType({
    "tilt": (Band("face_down_error_deg", high=15.0, unit="angle", strict=True),
             Band("lowest_above_table", -0.005, 0.015),
             Band("edge_slide", high=POSITION_TOLERANCE, strict=True)),
})
"""The check's bands (:attr:`Task.bands`): what :meth:`TiltTask.success` judges with."""


class TiltTask(Task):
    name = "tilt"
    skills = ("tilt",)
    object_sets = (
        ObjectSet(
            ObjectChoice("box", "grasped"),
            ObjectChoice("mustard_bottle", "distractor"),
            ObjectChoice("large_can", "distractor"),
        ),
        ObjectSet(
            ObjectChoice("cracker_box", "grasped"),
            ObjectChoice("mustard_bottle", "distractor",
                         {"length": 0.075, "width": 0.046, "height": 0.15}, "small mustard"),
            ObjectChoice("small_can", "distractor"),
        ),
        ObjectSet(
            ObjectChoice("sugar_box", "grasped"),
            ObjectChoice("mustard_bottle", "distractor",
                         {"length": 0.10, "width": 0.062, "height": 0.22}, "tall mustard"),
            ObjectChoice("tuna_can", "distractor"),
        ),
    )
    affordance_parts = MappingProxyType({"o1": {"support_side": ("side_yneg",)}})
    rules = MappingProxyType({
        "tilt": SkillRule(
            x=Goal(ZERO),
            y=Goal(pos("o1", "support_side", "y") + _BOTTOM_Z),
            z=Goal(_BOTTOM_Z - pos("o1", "support_side", "y"), noise=CONTACT_NOISE),
        )
    })

    release_at_end = True
    bands = BANDS

    def sample_layout(self, geometry, rng):
        box = geometry["o1"].model
        length, _, height = box.extents
        xy = np.array([rng.uniform(0.64, 0.74) + length / 2, rng.uniform(-0.02, 0.12)])
        T_box = place_pose(box, *xy, 0.0, self.table_z)
        lo, hi = geometry["o1"].bounds(T_box)
        hand_p = np.array([lo[0] + rng.uniform(0.02, 0.03), hi[1] - rng.uniform(0.005, 0.012),
                           hi[2] - rng.uniform(0.005, 0.012)])
        hand = pose(rot("z", GRASP_YAW), hand_p)
        # the box sweeps over y ∈ [y_min − height, y_min] as it tips: keep that free
        swept = (np.array([xy[0], lo[1] - height / 2]), 0.5 * float(np.hypot(length, height)))
        occupied = [(xy, footprint_radius(box)), swept]
        poses = {}
        for slot in ("o2", "o3"):
            model = geometry[slot].model
            r = footprint_radius(model)
            p = sample_free_spot(rng, (0.55, 0.95), (-0.38, 0.35), r, occupied, gap=0.04)
            occupied.append((p, r))
            poses[slot] = place_pose(model, *p, rng.uniform(-math.pi, math.pi), self.table_z)
        return Layout(hand=hand, grasp=np.linalg.inv(hand) @ T_box, poses=poses,
                      capture=self.capture_pose(geometry["o1"], rng))

    def waypoints(self, ctx: SkillContext, goal, rng):
        # see "Via points" in the module docstring
        lo, _ = object_box(ctx, "o1")  # the box stands square: its -y face, its bottom
        start = ctx.hand[:3, 3]
        pivot = vec(start[0], lo[1], lo[2])  # the edge the box turns about
        arc = ANGLE * float(np.linalg.norm(start[1:] - pivot[1:]))
        end_rot = rot("x", ANGLE) @ ctx.hand[:3, :3]
        return [Waypoint(goal, REACTION + arc / PUSH_SPEED, rot=end_rot, stop=True, pivot=pivot,
                         wobble=0.3)]

    def replay_objects(self, ctx: SkillContext, hand: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`move_objects` with the box raised out of the table (see the module
        docstring: the kinematic replay)."""
        out = self.move_objects(ctx, hand)
        out["o1"] = rest_on_table(out["o1"], ctx.geometry["o1"], ctx.table_z)
        return out

    def success(self, rollout: Rollout) -> Success:
        g = rollout.geometry["o1"]
        T0, T = rollout.poses["o1"][rollout.segments["tilt"][0]], rollout.poses["o1"][-1]
        normal = T[:3, :3] @ np.array([0.0, -1.0, 0.0])  # the former side_yneg face
        angle = math.degrees(math.acos(np.clip(-normal[2], -1.0, 1.0)))
        lowest = float(g.bounds(T)[0][2] - rollout.table_z)
        lo, hi = g.bounds(T0)  # the box stands square at the start
        edge = vec(0.5 * (lo[0] + hi[0]), lo[1], lo[2])  # the bottom edge's midpoint, -y side
        local = np.linalg.solve(T0[:3, :3], edge - T0[:3, 3])  # in the box's frame
        slide = float(np.linalg.norm((T[:3, :3] @ local + T[:3, 3] - edge)[:2]))
        details = {"face_down_error_deg": angle, "lowest_above_table": lowest, "edge_slide": slide}
        return Success.of(band_terms(self.bands["tilt"], details), details)


def rest_on_table(T: np.ndarray, geometry, table_z: float) -> np.ndarray:
    """Poses T (N, 4, 4) of an object with ``geometry`` (its hull), each one whose lowest point
    lies below ``table_z`` raised along z until it touches the table (a copy; others as given)."""
    T = np.array(T, dtype=np.float64, copy=True)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ValueError(f"rest_on_table: expected poses (N, 4, 4), got shape {T.shape}")
    lo, _ = geometry.bounds_along(T)
    T[:, 2, 3] += np.maximum(0.0, table_z - lo[:, 2])
    return T

"""The object catalogue: procedural meshes of the paper's objects with ground-truth parts.

Kroemer & Sukhatme demonstrate six tasks (place, push, tilt, cut, pour, wipe) with objects that
are "mostly from the YCB object set" (Sec. V-A, Fig. 5). Their models are not public, so this
module builds each object procedurally with trimesh (:mod:`skillprior.sim.world.meshes`), sized
like its YCB original, and labels every face with the part it belongs to (a cup's opening, a
knife's blade, a box's sides). Those labels are the ground truth that the perception stage's
part extraction is compared with, and the demonstrator's rules are written in terms of them.

API
---
* ``make_object(name, **overrides) -> ObjectModel``; ``list_objects()``; ``CATALOGUE[name]`` is the
  `ObjectSpec` (builder, default sizes, mass, YCB id, documented extents).
* ``ObjectModel`` (:mod:`skillprior.sim.world.object_model`): ``name``, ``mesh`` (trimesh,
  F faces), ``part_names`` (P,), ``face_part`` (F,) int64, ``mass`` (kg), ``collision`` (convex
  hulls), ``density``, ``extents``, ``part_id(name)``, ``part_areas()`` (P,),
  ``contains(points)`` and
  ``sample_points(n, rng) -> points (n, 3), normals (n, 3), part (n,)``.
* ``load_object`` / ``save_object``: a user's mesh with a part-label file
  (:mod:`skillprior.sim.world.user_meshes`).

Frame convention (every object, metres, float64)
------------------------------------------------
* z points up and the object rests on the plane z = 0 (its lowest point has z = 0).
* Round objects (cans, cups, mug, bowl, plate, bottles) have their axis of revolution on the
  z axis; a cup's or mug's handle points towards +x.
* Every other object has the centre of its bounding box footprint at x = y = 0.
* Elongated objects lie with their long axis along x. Grasped tools are modelled in the pose in
  which they are used, working end towards +x: the knife stands on its cutting edge (blade
  plane x-z, edge at z = 0, tip at +x), the screwdriver's tip and the spatula's blade point to
  +x (the spatula's blade lies flat on z = 0, its handle rises towards -x). Held tools need not
  rest stably in that pose; the demonstrator places them in the hand.
* Boxes stand as listed (x × y × z); `tilt` tips one over between two adjacent faces.

Sizes (x × y × z, metres) and masses
------------------------------------
YCB values are the nominal ones of Calli et al., "The YCB object and model set" (2015), as widely
reproduced (cross-checked against the bounds of the scanned YCB models where we had them; the
scans differ from the nominal numbers by a few millimetres). "—" marks a dimension YCB does not
give (or that is ours: a banana's curvature). The tests check every built mesh against this table.

==============  ====  ==========================================  ======  =====================
name            YCB   size (m)                                    mass kg parts
==============  ====  ==========================================  ======  =====================
cup             065*  rim dia 0.080 (base 0.060) × 0.070 high     0.030   bottom, body, opening,
                      (+ handle towards +x, to x = 0.063)                 inside, handle
mug             025   dia 0.090 × 0.081 high, 0.117 along x       0.118   as cup
bowl            024   dia 0.159 × 0.053                           0.147   bottom, outside,
                                                                          outer_lip, rim,
                                                                          inner_lip, inside
plate           029   dia 0.258 × 0.024                           0.279   bottom, underside,
                                                                          rim, top
large_can       002   dia 0.102 × 0.139 (master chef can)         0.414   bottom, side, top
small_can       005   dia 0.066 × 0.101 (tomato soup can)         0.349   bottom, side, top
tuna_can        007   dia 0.085 × 0.033                           0.171   bottom, side, top
bottle          —     dia 0.065 × 0.205, neck dia 0.028           0.300   bottom, body, neck,
                                                                          opening
mustard_bottle  006   0.095 × 0.058 × 0.190                       0.603   bottom, body, cap
wooden_block    036   0.200 × 0.085 × 0.085 (lying along x)       0.729   as box
box             —     0.200 × 0.120 × 0.080                       0.250   bottom, top,
                                                                          side_xpos, side_xneg,
                                                                          side_ypos, side_yneg
cracker_box     003   0.158 × 0.060 × 0.210 (upright)             0.411   as box
sugar_box       004   0.089 × 0.038 × 0.175 (upright)             0.514   as box
pudding_box     008   0.110 × 0.089 × 0.035 (flat)                0.187   as box
gelatin_box     009   0.085 × 0.073 × 0.028 (flat)                0.097   as box
sponge          026   0.114 × 0.072 × 0.014                       0.0062  bottom (wiping face),
                                                                          top, sides
cutting_board   —     0.300 × 0.200 × 0.015                       0.500   bottom, top, sides
banana          011   0.190 along x × 0.036 high (arc: y 0.058)   0.066   stem (-x), body,
                                                                          tip (+x), middle
knife           032   0.215 × 0.014 × 0.020                       0.031   handle, blade (+x)
screwdriver     043   0.215 long, handle dia 0.031                0.097   handle, shaft, tip (+x)
spatula         033   0.350 × 0.083 × 0.035                       0.0515  handle, blade (+x)
==============  ====  ==========================================  ======  =====================

(*) YCB's 065 cups are handle-less stacking cups; ours is a mid-sized one (rim 0.080, base 0.060,
0.070 high) with a handle added, as the project's task design asks (``handle=False`` drops it).
The bottle is a generic 500 ml bottle, closed at the top: its ``opening`` part is the mouth disc.
The bowl's ``rim`` is the flat annulus on top of its wall; ``outer_lip`` and ``inner_lip`` are the
top ``lip`` (default 1.5 cm, measured down from the rim along z on the outer wall; the inner
wall's band is the offset of the outer one) of its outer and inner wall, so that the opening
region rim + lips has a real thickness; ``outside`` and ``inside`` are the rest of each wall.
A box's four side faces are separate parts (``side_xpos`` … ``side_yneg``: the +x, −x, +y, −y
faces); the wooden block is built as a box. The banana's ``middle`` is the band of its central
quarter along the arc (where it is cut); ``body`` is the rest between stem and tip.
Containers (cup, mug, bowl, plate) are thin-walled and open. Masses are the YCB ones where there
is one; ``density`` is derived from them (see `ObjectModel.density`).

Size overrides
--------------
``make_object(name, **overrides)`` accepts the builder's size keywords (listed by
``CATALOGUE[name].defaults``) and ``mass``; without an explicit ``mass`` the mass scales with the
volume so that the density stays that of the default object.

Collision
---------
Every mesh is one closed, consistently outward-wound surface (watertight), so it can be
rendered and point-sampled. For physics, ``ObjectModel.collision`` holds a few convex hulls in
the object frame (one for convex objects; wall sectors for containers; segments for tools and
handles). No convex decomposition library is needed: pass each hull's vertices to SAPIEN, e.g.
``sapien.physx.PhysxCollisionShapeConvexMesh(hull.vertices.astype(np.float32), scale, material)``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cache
from types import MappingProxyType
from typing import Any

from skillprior.sim.world.meshes import (
    build_banana,
    build_bottle,
    build_bowl,
    build_box,
    build_can,
    build_cup,
    build_knife,
    build_mustard,
    build_plate,
    build_screwdriver,
    build_slab,
    build_spatula,
)
from skillprior.sim.world.object_model import ObjectModel

# --------------------------------------------------------------------------------------------
# The catalogue
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ObjectSpec:
    """How to build one catalogue object.

    Attributes:
        builder: ``builder(name, mass, description, **size) -> ObjectModel``.
        defaults: default size keywords (metres), the keys ``make_object`` accepts.
        mass: kilograms at the default size.
        ycb: YCB id ("" if not a YCB object).
        nominal_extents: documented (x, y, z) bounding-box size in metres; None where undefined.
        description: one line.
    """

    builder: Callable[..., ObjectModel]
    defaults: Mapping[str, Any]
    mass: float
    ycb: str
    nominal_extents: tuple[float | None, float | None, float | None]
    description: str


def _spec(builder: Callable[..., ObjectModel], mass: float, ycb: str,
          extents: tuple[float | None, float | None, float | None], description: str,
          **defaults: Any) -> ObjectSpec:
    return ObjectSpec(builder, MappingProxyType(defaults), mass, ycb, extents, description)


CATALOGUE: Mapping[str, ObjectSpec] = MappingProxyType({
    "cup": _spec(build_cup, 0.030, "065", (None, 0.080, 0.070),
                 "tapered cup modelled on the mid-size YCB 065 cups, with a handle at +x",
                 top_diameter=0.080, bottom_diameter=0.060, height=0.070, wall=0.003,
                 handle=True),
    "mug": _spec(build_cup, 0.118, "025", (0.117, 0.090, 0.081),
                 "YCB 025 mug: straight thin-walled cylinder with a handle at +x",
                 top_diameter=0.090, bottom_diameter=0.090, height=0.081, wall=0.004,
                 handle=True, handle_reach=0.023, handle_width=0.014, handle_thickness=0.010),
    "bowl": _spec(build_bowl, 0.147, "024", (0.159, 0.159, 0.053), "YCB 024 bowl",
                  diameter=0.159, height=0.053, foot_diameter=0.070, wall=0.004, lip=0.015),
    "plate": _spec(build_plate, 0.279, "029", (0.258, 0.258, 0.024), "YCB 029 plate",
                   diameter=0.258, height=0.024, foot_diameter=0.160, wall=0.004),
    "large_can": _spec(build_can, 0.414, "002", (0.102, 0.102, 0.139),
                       "YCB 002 master chef (coffee) can", diameter=0.102, height=0.139),
    "small_can": _spec(build_can, 0.349, "005", (0.066, 0.066, 0.101),
                       "YCB 005 tomato soup can", diameter=0.066, height=0.101),
    "tuna_can": _spec(build_can, 0.171, "007", (0.085, 0.085, 0.033), "YCB 007 tuna fish can",
                      diameter=0.085, height=0.033),
    "bottle": _spec(build_bottle, 0.300, "", (0.065, 0.065, 0.205),
                    "generic 500 ml bottle, closed (opening = mouth disc), not YCB",
                    diameter=0.065, height=0.205, neck_diameter=0.028, neck_height=0.030),
    "mustard_bottle": _spec(build_mustard, 0.603, "006", (0.095, 0.058, 0.190),
                            "YCB 006 mustard bottle (elliptical body, cap with nozzle)",
                            length=0.095, width=0.058, height=0.190),
    "wooden_block": _spec(build_box, 0.729, "036", (0.200, 0.085, 0.085),
                          "YCB 036 wood block, lying along x",
                          length=0.200, width=0.085, height=0.085),
    "box": _spec(build_box, 0.250, "", (0.200, 0.120, 0.080), "generic cardboard box",
                 length=0.200, width=0.120, height=0.080),
    "cracker_box": _spec(build_box, 0.411, "003", (0.158, 0.060, 0.210),
                         "YCB 003 cracker box, upright", length=0.158, width=0.060,
                         height=0.210),
    "sugar_box": _spec(build_box, 0.514, "004", (0.089, 0.038, 0.175),
                       "YCB 004 sugar box, upright", length=0.089, width=0.038, height=0.175),
    "pudding_box": _spec(build_box, 0.187, "008", (0.110, 0.089, 0.035),
                         "YCB 008 pudding box, lying flat", length=0.110, width=0.089,
                         height=0.035),
    "gelatin_box": _spec(build_box, 0.097, "009", (0.085, 0.073, 0.028),
                         "YCB 009 gelatin box, lying flat", length=0.085, width=0.073,
                         height=0.028),
    "sponge": _spec(build_slab, 0.0062, "026", (0.114, 0.072, 0.014),
                    "YCB 026 sponge; its bottom is the wiping face",
                    length=0.114, width=0.072, height=0.014),
    "cutting_board": _spec(build_slab, 0.500, "", (0.300, 0.200, 0.015),
                           "wooden cutting board, not YCB", length=0.300, width=0.200,
                           height=0.015),
    "banana": _spec(build_banana, 0.066, "011", (0.190, None, 0.036),
                    "YCB 011 banana lying on its side, curving to +y, stem at -x",
                    length=0.190, diameter=0.036, curvature=0.035),
    "knife": _spec(build_knife, 0.031, "032", (0.215, 0.014, 0.020),
                   "YCB 032 table knife standing on its edge, tip at +x",
                   length=0.215, handle_length=0.090, blade_height=0.020, thickness=0.014),
    "screwdriver": _spec(build_screwdriver, 0.097, "043", (0.215, 0.031, 0.031),
                         "YCB 043 phillips screwdriver, tip at +x",
                         length=0.215, handle_diameter=0.031, handle_length=0.095,
                         shaft_diameter=0.006, tip_length=0.015),
    "spatula": _spec(build_spatula, 0.0515, "033", (0.350, 0.083, 0.035),
                     "YCB 033 spatula, blade flat at +x, handle rising to -x",
                     length=0.350, blade_length=0.110, blade_width=0.083, height=0.035),
})


def list_objects() -> list[str]:
    """Names of the catalogue objects, sorted."""
    return sorted(CATALOGUE)


@cache
def _default_volume(name: str) -> float:
    spec = CATALOGUE[name]
    return spec.builder(name, spec.mass, spec.description, **spec.defaults).volume


def make_object(name: str, **overrides: Any) -> ObjectModel:
    """Build catalogue object ``name``; keyword overrides change its size (metres) or mass (kg).

    Without an explicit ``mass`` a resized object keeps the default object's density.
    """
    try:
        spec = CATALOGUE[name]
    except KeyError:
        raise KeyError(f"unknown object {name!r}; known: {', '.join(list_objects())}") from None
    mass = overrides.pop("mass", None)
    unknown = sorted(set(overrides) - set(spec.defaults))
    if unknown:
        raise TypeError(
            f"{name}: unknown size override(s) {unknown}; accepted: "
            f"{sorted(spec.defaults)} and 'mass'"
        )
    size = {**spec.defaults, **overrides}
    model = spec.builder(name, spec.mass if mass is None else float(mass), spec.description,
                         **size)
    if mass is None and overrides:
        scaled = spec.mass * model.volume / _default_volume(name)
        model = ObjectModel(model.name, model.mesh, model.part_names, model.face_part, scaled,
                            model.collision, model.description)
    return model

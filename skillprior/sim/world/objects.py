"""The object catalogue: procedural meshes of the paper's objects with ground-truth parts.

Kroemer & Sukhatme demonstrate six tasks (place, push, tilt, cut, pour, wipe) with objects that
are "mostly from the YCB object set" (Sec. V-A, Fig. 5). Their models are not public, so this
module builds each object procedurally with trimesh, sized like its YCB original, and labels every
face with the part it belongs to (a cup's opening, a knife's blade, a box's sides). Those labels
are the ground truth that the perception stage's part extraction is compared with, and the
demonstrator's rules are written in terms of them.

API
---
* ``make_object(name, **overrides) -> ObjectModel``; ``list_objects()``; ``CATALOGUE[name]`` is the
  `ObjectSpec` (builder, default sizes, mass, YCB id, documented extents).
* ``ObjectModel``: ``name``, ``mesh`` (trimesh, F faces), ``part_names`` (P,), ``face_part`` (F,)
  int64, ``mass`` (kg), ``collision`` (convex hulls), ``density``, ``extents``, ``part_id(name)``,
  ``part_areas()`` (P,), ``contains(points)`` and
  ``sample_points(n, rng) -> points (n, 3), normals (n, 3), part (n,)``.
* ``load_object`` / ``save_object``: a user's mesh with a part-label file (below).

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

User meshes
-----------
``load_object(mesh_path, part_label_path)`` reads any mesh trimesh can read (PLY/OBJ/STL/OFF/GLB;
faces are kept in file order) and a part-label file, either

* ``.json``: ``{"part name": [face index, ...], ...}``, every face listed exactly once, or
* ``.npy``: an integer array of shape ``(n_faces,)``, one part index per face, with the names
  passed as ``part_names=`` (default ``part_0``, ``part_1``, ...).

``save_object`` writes both files; mismatched face counts and unknown formats raise ``ValueError``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from itertools import pairwise
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import trimesh

__all__ = [
    "CATALOGUE",
    "ObjectModel",
    "ObjectSpec",
    "list_objects",
    "load_object",
    "make_object",
    "save_object",
    "winding_number",
]

N_AROUND = 32  # vertices around a round cross-section
_ARRAY = np.ndarray


# --------------------------------------------------------------------------------------------
# The object model
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """One object: a closed triangle mesh in the object frame, with a part label per face.

    Attributes:
        name: catalogue name (or the user's name for a loaded mesh).
        mesh: the surface, outward-wound; treat it as read-only.
        part_names: the part names; part ``i`` is ``part_names[i]``.
        face_part: ``(n_faces,)`` int64, the part index of each face of ``mesh``.
        mass: kilograms.
        collision: convex hulls (object frame) approximating the volume, for physics.
        description: where the object comes from.
    """

    name: str
    mesh: trimesh.Trimesh
    part_names: tuple[str, ...]
    face_part: _ARRAY
    mass: float
    collision: tuple[trimesh.Trimesh, ...] = field(default=())
    description: str = ""

    def __post_init__(self) -> None:
        labels = np.array(self.face_part, dtype=np.int64).reshape(-1)
        n_faces = len(self.mesh.faces)
        if labels.shape != (n_faces,):
            raise ValueError(
                f"{self.name}: {labels.size} part labels for a mesh with {n_faces} faces"
            )
        names = tuple(str(p) for p in self.part_names)
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: duplicate part names {names}")
        if n_faces and (labels.min() < 0 or labels.max() >= len(names)):
            raise ValueError(
                f"{self.name}: part labels must lie in [0, {len(names)}), "
                f"got [{labels.min()}, {labels.max()}]"
            )
        empty = [names[i] for i in range(len(names)) if not np.any(labels == i)]
        if empty:
            raise ValueError(f"{self.name}: parts without faces: {empty}")
        if not self.mass > 0:
            raise ValueError(f"{self.name}: mass must be positive, got {self.mass}")
        labels.flags.writeable = False
        object.__setattr__(self, "face_part", labels)
        object.__setattr__(self, "part_names", names)
        object.__setattr__(self, "collision", tuple(self.collision))
        object.__setattr__(self, "mass", float(self.mass))

    # -- sizes ---------------------------------------------------------------------------------

    @property
    def n_parts(self) -> int:
        return len(self.part_names)

    @property
    def bounds(self) -> _ARRAY:
        """(2, 3): min and max corner of the axis-aligned bounding box."""
        return np.asarray(self.mesh.bounds, dtype=np.float64)

    @property
    def extents(self) -> _ARRAY:
        """(3,): bounding-box size along x, y, z."""
        return self.bounds[1] - self.bounds[0]

    @property
    def volume(self) -> float:
        """Volume enclosed by the mesh (m³; the material of a thin-walled container)."""
        return float(self.mesh.volume)

    @property
    def density(self) -> float:
        """kg/m³ such that the collision hulls, filled at this density, weigh ``mass``.

        This is what a physics engine that integrates density over the collision shapes needs.
        """
        vol = sum(float(h.volume) for h in self.collision) or self.volume
        return self.mass / vol

    def part_id(self, name: str) -> int:
        try:
            return self.part_names.index(name)
        except ValueError:
            raise KeyError(f"{self.name} has no part {name!r}; parts: {self.part_names}") from None

    def part_areas(self) -> _ARRAY:
        """(n_parts,): surface area of each part (m²)."""
        return np.bincount(
            self.face_part, weights=self.mesh.area_faces, minlength=self.n_parts
        ).astype(np.float64)

    # -- sampling ------------------------------------------------------------------------------

    def sample_points(self, n: int, rng: np.random.Generator) -> tuple[_ARRAY, _ARRAY, _ARRAY]:
        """Sample ``n`` points uniformly by area on the surface.

        Returns:
            points ``(n, 3)`` float64, outward unit normals ``(n, 3)`` float64 (the face normals)
            and part indices ``(n,)`` int64. The same generator state gives the same samples.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        n = int(n)
        if n < 0:
            raise ValueError(f"n must be non-negative, got {n}")
        areas = np.asarray(self.mesh.area_faces, dtype=np.float64)
        face = rng.choice(len(areas), size=n, p=areas / areas.sum())
        u, v = rng.random((2, n))
        flip = u + v > 1.0
        u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
        tri = np.asarray(self.mesh.triangles, dtype=np.float64)[face]
        points = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (
            tri[:, 2] - tri[:, 0]
        )
        normals = np.asarray(self.mesh.face_normals, dtype=np.float64)[face]
        return points, normals, self.face_part[face].copy()

    def contains(self, points: _ARRAY) -> _ARRAY:
        """(m,) bool: whether each point lies inside the (closed) mesh, by winding number."""
        return winding_number(self.mesh, points) > 0.5


def winding_number(mesh: trimesh.Trimesh, points: _ARRAY, chunk: int = 256) -> _ARRAY:
    """Generalised winding number of ``points`` (m, 3) w.r.t. ``mesh``: ~1 inside, ~0 outside.

    Exact for closed, outward-wound meshes and needs no ray-casting backend.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    out = np.empty(len(pts))
    for s in range(0, len(pts), chunk):
        d = tri[None] - pts[s : s + chunk, None, None, :]  # (c, F, 3, 3)
        a, b, c = d[..., 0, :], d[..., 1, :], d[..., 2, :]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = np.einsum("...i,...i", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("...i,...i", a, b) * lc
            + np.einsum("...i,...i", b, c) * la
            + np.einsum("...i,...i", c, a) * lb
        )
        out[s : s + chunk] = np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)
    return out


# --------------------------------------------------------------------------------------------
# Mesh construction: lofts through rings of vertices
# --------------------------------------------------------------------------------------------


@dataclass
class _Geometry:
    """A mesh under construction: vertices, faces, per-face labels, point groups for hulls."""

    vertices: _ARRAY
    faces: _ARRAY
    labels: _ARRAY
    offsets: list[int]  # first vertex of each ring
    hull_groups: list[_ARRAY] = field(default_factory=list)


def _loft(rings: Sequence[_ARRAY], seg_labels: Sequence[Any]) -> _Geometry:
    """Connect consecutive rings of vertices into a closed surface.

    Each ring is (n, 3) with the same n, or (1, 3) for a pole (a fan closes the surface there).
    ``seg_labels[i]`` labels the faces between ring i and i+1: an int, or (n,) ints per cell.
    Consecutive rings are wound consistently; `_finish` makes the result point outwards.
    """
    rings = [np.asarray(r, dtype=np.float64).reshape(-1, 3) for r in rings]
    if len(seg_labels) != len(rings) - 1:
        raise ValueError("need one label per pair of consecutive rings")
    sizes = {len(r) for r in rings if len(r) > 1}
    if len(sizes) != 1:
        raise ValueError(f"rings must share one vertex count, got {sorted(sizes)}")
    (n,) = sizes
    offsets = np.cumsum([0] + [len(r) for r in rings[:-1]]).tolist()
    k = np.arange(n)
    k1 = (k + 1) % n
    faces, labels = [], []
    for i in range(len(rings) - 1):
        oa, ob = offsets[i], offsets[i + 1]
        lab = np.broadcast_to(np.asarray(seg_labels[i], dtype=np.int64), (n,))
        pa, pb = len(rings[i]) == 1, len(rings[i + 1]) == 1
        if pa and pb:
            raise ValueError("two consecutive poles")
        if pa:
            faces.append(np.stack([np.full(n, oa), ob + k1, ob + k], axis=1))
            labels.append(lab)
        elif pb:
            faces.append(np.stack([oa + k, oa + k1, np.full(n, ob)], axis=1))
            labels.append(lab)
        else:
            faces.append(np.stack([oa + k, oa + k1, ob + k1], axis=1))
            faces.append(np.stack([oa + k, ob + k1, ob + k], axis=1))
            labels += [lab, lab]
    return _Geometry(
        vertices=np.concatenate(rings),
        faces=np.concatenate(faces).astype(np.int64),
        labels=np.concatenate(labels),
        offsets=offsets,
    )


def _thetas(n: int = N_AROUND, gap: float | None = None) -> _ARRAY:
    """Angles around a ring; with ``gap`` the first cell spans [-gap/2, gap/2] (a handle's hole)."""
    if gap is None:
        return 2.0 * np.pi * np.arange(n) / n
    a = gap / 2.0
    return np.concatenate([[-a], a + (2.0 * np.pi - 2.0 * a) * np.arange(n - 1) / (n - 1)])


def _ring(r: float, z: float, thetas: _ARRAY, ry: float | None = None) -> _ARRAY:
    """Horizontal ring of radius r (ellipse with y semi-axis ry) at height z; (1, 3) if r = 0."""
    if r == 0.0:
        return np.array([[0.0, 0.0, z]])
    ry = r if ry is None else ry
    return np.stack(
        [r * np.cos(thetas), ry * np.sin(thetas), np.full(len(thetas), float(z))], axis=1
    )


def _revolve(profile: Sequence[tuple[float, float]], seg_labels: Sequence[Any],
             thetas: _ARRAY | None = None) -> _Geometry:
    """Surface of revolution about z of a profile of (r, z) points from axis to axis."""
    thetas = _thetas() if thetas is None else thetas
    return _loft([_ring(r, z, thetas) for r, z in profile], seg_labels)


def _rings_between(g: _Geometry, i0: int, i1: int) -> _ARRAY:
    """Vertices of rings i0..i1 (inclusive) of a loft."""
    stops = [*g.offsets[1:], len(g.vertices)]
    return g.vertices[g.offsets[i0] : stops[i1]]


def _sector_hulls(g: _Geometry, bands: Sequence[tuple[int, int]], n_around: int,
                  cells: int = 2) -> list[_ARRAY]:
    """Point groups for the convex hulls of a revolved wall: angular sectors × ring bands."""
    groups = []
    for i0, i1 in bands:
        for s in range(0, n_around, cells):
            ks = [(s + c) % n_around for c in range(cells + 1)]
            idx = [g.offsets[j] + k for j in range(i0, i1 + 1) for k in ks]
            groups.append(g.vertices[idx])
    return groups


def _finish(name: str, g: _Geometry, part_names: Sequence[str], mass: float,
            description: str, centre_xy: bool, convex: bool = False) -> ObjectModel:
    """Put the object on z = 0 (and centre its footprint), orient it outwards, build hulls."""
    v = g.vertices.copy()
    shift = np.zeros(3)
    lo, hi = v.min(axis=0), v.max(axis=0)
    shift[2] = -lo[2]
    if centre_xy:
        shift[:2] = -(lo[:2] + hi[:2]) / 2.0
    v += shift
    faces = g.faces
    mesh = trimesh.Trimesh(vertices=v, faces=faces, process=False)
    if mesh.volume < 0:
        faces = faces[:, ::-1].copy()
        mesh = trimesh.Trimesh(vertices=v, faces=faces, process=False)
    groups = [v] if convex else [p + shift for p in g.hull_groups]
    hulls = tuple(trimesh.convex.convex_hull(p) for p in groups)
    return ObjectModel(
        name=name, mesh=mesh, part_names=tuple(part_names), face_part=g.labels,
        mass=mass, collision=hulls, description=description,
    )


def _section(x: float, yb: float, zb: float, yt: float, zt: float, a: float, eb: float,
             et: float, yc: float = 0.0) -> _ARRAY:
    """Convex 8-gon in the plane x = const: bottom flat half-width yb at zb, top flat yt at zt,
    sides at y = ±a between zb + eb and zt - et. Counter-clockwise seen from +x."""
    yz = [(yb, zb), (a, zb + eb), (a, zt - et), (yt, zt),
          (-yt, zt), (-a, zt - et), (-a, zb + eb), (-yb, zb)]
    return np.array([[x, yc + y, z] for y, z in yz])


def _tube_ring(x: float, r: float, zc: float, thetas: _ARRAY) -> _ARRAY:
    """Circle of radius r about an axis parallel to x at height zc, in the plane x = const."""
    return np.stack([np.full(len(thetas), x), r * np.cos(thetas), zc + r * np.sin(thetas)], 1)


# --------------------------------------------------------------------------------------------
# Builders (all lengths in metres)
# --------------------------------------------------------------------------------------------

_BOX_PARTS = ("bottom", "top", "side_xpos", "side_xneg", "side_ypos", "side_yneg")


def _box_geometry(length: float, width: float, height: float, side_labels: Sequence[int],
                  bottom: int, top: int) -> _Geometry:
    hx, hy = length / 2.0, width / 2.0
    # corners at 45°, 135°, 225°, 315°: the cells between them are the +y, -x, -y, +x faces
    corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])

    def ring(z: float) -> _ARRAY:
        return np.column_stack([corners, np.full(4, z)])

    rings = [[[0.0, 0.0, 0.0]], ring(0.0), ring(height), [[0.0, 0.0, height]]]
    return _loft(rings, [bottom, np.asarray(side_labels), top])


def _build_box(name: str, mass: float, description: str, *, length: float, width: float,
               height: float) -> ObjectModel:
    # part indices follow _BOX_PARTS; side cells are +y, -x, -y, +x
    g = _box_geometry(length, width, height, side_labels=[4, 3, 5, 2], bottom=0, top=1)
    return _finish(name, g, _BOX_PARTS, mass, description, centre_xy=True, convex=True)


def _build_slab(name: str, mass: float, description: str, *, length: float, width: float,
                height: float) -> ObjectModel:
    """A box whose four sides form one part: parts bottom, top, sides."""
    g = _box_geometry(length, width, height, side_labels=[2, 2, 2, 2], bottom=0, top=1)
    return _finish(name, g, ("bottom", "top", "sides"), mass, description, centre_xy=True,
                   convex=True)


def _build_can(name: str, mass: float, description: str, *, diameter: float,
               height: float) -> ObjectModel:
    r = diameter / 2.0
    g = _revolve([(0.0, 0.0), (r, 0.0), (r, height), (0.0, height)], [0, 1, 2])
    return _finish(name, g, ("bottom", "side", "top"), mass, description, centre_xy=False,
                   convex=True)


def _container(outer: _ARRAY, inner: _ARRAY, floor: float, thetas: _ARRAY,
               bands: Sequence[tuple[int, int]] | None,
               labels: Sequence[int] | None = None) -> _Geometry:
    """Thin-walled open container revolved about z.

    ``outer``: (m, 2) (r, z) from the outer bottom edge (z = 0) up to the rim; ``inner``: (k, 2)
    from the inner rim edge down to the inner floor edge (z = floor). Labels (default): 0 bottom
    (outer floor), 1 outer wall, 2 rim, 3 inside (inner wall and floor); ``labels`` (m + k + 1)
    overrides them per profile segment (pole → outer, outer wall, rim, inner wall, → pole).
    ``bands`` pair outer and inner ring indices for the wall hulls (None: one band over the
    whole wall).
    """
    m, k = len(outer), len(inner)
    profile = [(0.0, 0.0), *map(tuple, outer), *map(tuple, inner), (0.0, floor)]
    if labels is None:
        labels = [0] + [1] * (m - 1) + [2] + [3] * (k - 1) + [3]
    elif len(labels) != m + k + 1:  # pragma: no cover - construction error
        raise ValueError(f"need {m + k + 1} segment labels, got {len(labels)}")
    g = _revolve(profile, labels, thetas)
    n = len(thetas)
    # floor slab: outer bottom ring, inner floor ring and the two poles
    floor_pts = np.concatenate([_rings_between(g, 0, 1), _rings_between(g, m + k, m + k + 1)])
    g.hull_groups.append(floor_pts)
    if bands is None:
        g.hull_groups += _sector_hulls(g, [(1, m + k)], n)
    else:
        for o0, o1, i0, i1 in bands:  # ring indices on the outer and the inner wall
            for s in range(0, n, 2):
                ks = [(s + c) % n for c in range(3)]
                idx = [g.offsets[j] + kk for j in (*range(o0, o1 + 1), *range(i0, i1 + 1))
                       for kk in ks]
                g.hull_groups.append(g.vertices[idx])
    return g


def _offset_profile(outer: _ARRAY, tangents: _ARRAY, thickness: float) -> _ARRAY:
    """Inner wall: the outer profile moved inwards along its normals by ``thickness``."""
    t = tangents / np.linalg.norm(tangents, axis=1, keepdims=True)
    normals = np.column_stack([t[:, 1], -t[:, 0]])  # outward for a wall going up and out
    return outer - thickness * normals


def _build_bowl_like(name: str, mass: float, description: str, part_names: Sequence[str], *,
                     diameter: float, height: float, foot_diameter: float,
                     wall: float, lip: float | None = None) -> ObjectModel:
    """Bowl or plate: a flat foot, a quarter-ellipse wall up to a vertical rim.

    Without ``lip``: parts bottom, outer wall, rim, inside (4 names). With ``lip`` (m): the top
    ``lip`` of the outer wall (down from the rim along z; one profile ring is put exactly there)
    and its inner partner band are parts of their own: bottom, outer wall, outer lip, rim,
    inner lip, inside (6 names).
    """
    rf, rt = foot_diameter / 2.0, diameter / 2.0
    s = np.linspace(0.0, np.pi / 2.0, 9)
    split = None
    if lip is not None:
        if not 0.0 < lip < height:
            raise ValueError(f"{name}: lip must lie in (0, height = {height}), got {lip}")
        s_lip = float(np.arccos(lip / height))  # z = height (1 − cos s) = height − lip
        split = 1 + int(np.argmin(np.abs(s[1:-1] - s_lip)))
        s[split] = s_lip
    outer = np.column_stack([rf + (rt - rf) * np.sin(s), height * (1.0 - np.cos(s))])
    tang = np.column_stack([(rt - rf) * np.cos(s), height * np.sin(s)])
    inner = _offset_profile(outer, tang, wall)[::-1]
    m = len(outer)
    labels = None
    if split is not None:
        # segments: pole → outer ring 0; outer j → j + 1 (j < m − 1); rim; inner i → i + 1
        # (inner ring i is outer ring m − 1 − i); inner ring m − 1 → floor pole
        outer_segs = [1 if j < split else 2 for j in range(m - 1)]
        inner_segs = [4 if m - 1 - i > split else 5 for i in range(m - 1)]
        labels = [0, *outer_segs, 3, *inner_segs, 5]
    # ring j of the outer wall is ring 1 + j; its inner partner is ring 2m - j
    bands = [(1 + j, 3 + j, 2 * m - j - 2, 2 * m - j) for j in range(0, m - 1, 2)]
    g = _container(outer, inner, wall, _thetas(), bands, labels)
    return _finish(name, g, part_names, mass, description, centre_xy=False)


def _build_bowl(name: str, mass: float, description: str, **size: float) -> ObjectModel:
    return _build_bowl_like(name, mass, description,
                            ("bottom", "outside", "outer_lip", "rim", "inner_lip", "inside"),
                            **size)


def _build_plate(name: str, mass: float, description: str, **size: float) -> ObjectModel:
    return _build_bowl_like(name, mass, description, ("bottom", "underside", "rim", "top"),
                            **size)


def _build_cup(name: str, mass: float, description: str, *, top_diameter: float,
               bottom_diameter: float, height: float, wall: float, handle: bool = True,
               handle_reach: float = 0.025, handle_width: float = 0.012,
               handle_thickness: float = 0.007) -> ObjectModel:
    """Tapered thin-walled cup (a mug when both diameters agree), optionally with a handle.

    The handle is a bar of rectangular cross-section that leaves the outer wall through two
    holes (one grid cell each) and bulges ``handle_reach`` beyond the wall towards +x.
    """
    rb, rt = bottom_diameter / 2.0, top_diameter / 2.0
    floor = wall + 0.001

    def r_out(z: float) -> float:
        return rb + (rt - rb) * z / height

    z_a, z_b = 0.25 * height, 0.78 * height  # handle attachment heights (centres)
    hh = handle_thickness / 2.0
    holes = [(z_a - hh, z_a + hh), (z_b - hh, z_b + hh)] if handle else []
    zs = [z for z in np.linspace(0.0, height, 8)
          if all(not (lo - 0.002 < z < hi + 0.002) for lo, hi in holes)]
    zs = sorted({*zs, *(z for h in holes for z in h)})
    outer = np.array([(r_out(z), z) for z in zs])
    inner = np.array([(rt - wall, height), (r_out(floor) - wall, floor)])
    gap = 2.0 * np.arcsin(handle_width / 2.0 / r_out(z_a)) if handle else None
    thetas = _thetas(N_AROUND, gap)
    g = _container(outer, inner, floor, thetas, bands=None)
    parts = ["bottom", "body", "opening", "inside"]
    if handle:
        _add_handle(g, zs, holes, r_out, thetas, handle_reach, label=4)
        parts.append("handle")
    return _finish(name, g, parts, mass, description, centre_xy=False)


def _add_handle(g: _Geometry, zs: list[float], holes: list[tuple[float, float]],
                r_out: Callable[[float], float], thetas: _ARRAY, reach: float, label: int,
                n_seg: int = 16) -> None:
    """Stitch a D-shaped bar into two one-cell holes of a loft's outer wall (cell 0 at +x)."""
    ring_of = {z: 1 + i for i, z in enumerate(zs)}  # ring 0 is the bottom pole

    def corners(lo: float, hi: float) -> list[int]:
        # (y-, low), (y+, low), (y+, high), (y-, high): theta -gap/2 is vertex 0, +gap/2 vertex 1
        jl, jh = g.offsets[ring_of[lo]], g.offsets[ring_of[hi]]
        return [jl, jl + 1, jh + 1, jh]

    (a_lo, a_hi), (b_lo, b_hi) = holes
    hole_a, hole_b = corners(a_lo, a_hi), corners(b_lo, b_hi)
    # drop the two triangles of each hole cell
    drop = np.zeros(len(g.faces), dtype=bool)
    for hole in (hole_a, hole_b):
        drop |= np.isin(g.faces, hole).all(axis=1)
    if drop.sum() != 4:  # pragma: no cover - construction error
        raise RuntimeError("handle holes must be single grid cells")
    faces, labels = [g.faces[~drop]], [g.labels[~drop]]

    half_w = abs(g.vertices[hole_a[1], 1])
    hh = (a_hi - a_lo) / 2.0
    za, zb = (a_lo + a_hi) / 2.0, (b_lo + b_hi) / 2.0
    xa, xb = r_out(za) * np.cos(thetas[1]), r_out(zb) * np.cos(thetas[1])
    hz = (zb - za) / 2.0
    phis = np.linspace(-np.pi / 2.0, np.pi / 2.0, n_seg + 1)[1:-1]
    new_v, rings = [], [hole_a]
    n0 = len(g.vertices)
    for phi in phis:
        w = (np.sin(phi) + 1.0) / 2.0
        p = np.array([xa + (xb - xa) * w + reach * np.cos(phi), (za + zb) / 2.0 + hz * np.sin(phi)])
        t = np.array([-reach * np.sin(phi) + (xb - xa) / 2.0 * np.cos(phi), hz * np.cos(phi)])
        t /= np.linalg.norm(t)
        nrm = np.array([-t[1], t[0]])  # in-plane normal: +z at the lower hole
        ring = []
        for sy, sn in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            xz = p + sn * hh * nrm
            ring.append(n0 + len(new_v))
            new_v.append([xz[0], sy * half_w, xz[1]])
        rings.append(ring)
    # the upper hole seen along the bar's direction (-x): its "low" side is the high z
    rings.append([hole_b[3], hole_b[2], hole_b[1], hole_b[0]])
    tube = []
    for ra, rb in pairwise(rings):
        for c in range(4):
            c1 = (c + 1) % 4
            tube += [[ra[c], ra[c1], rb[c1]], [ra[c], rb[c1], rb[c]]]
    tube = np.array(tube, dtype=np.int64)
    vertices = np.concatenate([g.vertices, np.array(new_v)])
    rest = np.concatenate(faces)
    for cand in (tube, tube[:, ::-1]):
        test = trimesh.Trimesh(vertices, np.concatenate([rest, cand]), process=False)
        if test.is_winding_consistent:
            tube = cand
            break
    else:  # pragma: no cover - construction error
        raise RuntimeError("could not orient the handle consistently")
    g.vertices = vertices
    g.faces = np.concatenate([rest, tube])
    g.labels = np.concatenate([*labels, np.full(len(tube), label, dtype=np.int64)])
    pts = [vertices[r] for r in rings]
    for s in range(0, len(pts) - 1, 4):
        g.hull_groups.append(np.concatenate(pts[s : s + 5]))


def _build_bottle(name: str, mass: float, description: str, *, diameter: float, height: float,
                  neck_diameter: float, neck_height: float) -> ObjectModel:
    r, rn = diameter / 2.0, neck_diameter / 2.0
    z_sh = height - neck_height  # top of the shoulder, bottom of the neck
    z_body = z_sh - 1.8 * (r - rn)  # top of the cylindrical body
    s = np.linspace(0.0, np.pi / 2.0, 6)[1:]
    shoulder = [(rn + (r - rn) * np.cos(t), z_body + (z_sh - z_body) * np.sin(t)) for t in s]
    profile = [(0.0, 0.0), (r - 0.003, 0.0), (r, 0.004), (r, z_body), *shoulder,
               (rn, height - 0.002), (rn - 0.001, height), (0.0, height)]
    # labels: 0 bottom, 1 body, 2 neck, 3 opening
    n_sh = len(shoulder)
    labels = [0, 1, 1, *[1] * n_sh, 2, 2, 3]
    g = _revolve(profile, labels)
    body_end = 3 + n_sh  # ring index of the neck's first ring
    g.hull_groups = [_rings_between(g, 0, 3), _rings_between(g, 3, body_end),
                     _rings_between(g, body_end, len(profile) - 1)]
    return _finish(name, g, ("bottom", "body", "neck", "opening"), mass, description,
                   centre_xy=False)


def _build_mustard(name: str, mass: float, description: str, *, length: float, width: float,
                   height: float) -> ObjectModel:
    """Elliptical body (length along x, width along y), a shoulder, a cap with a nozzle."""
    a, b = length / 2.0, width / 2.0
    rc = 0.016  # cap radius
    th = _thetas()
    z_body, z_cap = height * 0.74, height * 0.85
    stations = [  # (semi-axis x, semi-axis y, z, label of the segment that ends here)
        (0.94 * a, 0.94 * b, 0.0, 0),
        (a, b, 0.005, 1),
        (a, b, z_body, 1),
        (0.75 * a, 0.8 * b, z_body + 0.4 * (z_cap - z_body), 1),
        (rc, rc, z_cap, 1),
        (rc, rc, height - 0.014, 2),
        (0.004, 0.004, height, 2),
    ]
    rings = [np.array([[0.0, 0.0, 0.0]])] + [_ring(sa, z, th, sb) for sa, sb, z, _ in stations]
    rings.append(np.array([[0.0, 0.0, height]]))
    labels = [lab for *_, lab in stations] + [2]
    g = _loft(rings, labels)
    g.hull_groups = [_rings_between(g, 0, 3), _rings_between(g, 3, 5),
                     _rings_between(g, 5, len(rings) - 1)]
    return _finish(name, g, ("bottom", "body", "cap"), mass, description, centre_xy=False)


def _build_knife(name: str, mass: float, description: str, *, length: float, handle_length: float,
                 blade_height: float, thickness: float) -> ObjectModel:
    """Table knife standing on its edge (z = 0), blade plane x-z, tip at +x; parts handle, blade."""
    x0 = -length / 2.0
    x_bolster = x0 + handle_length
    x_blade = x_bolster + 0.005
    a = thickness / 2.0
    zh0, zh1 = 0.002, blade_height + 0.0005  # handle bottom and top
    rings = []
    # handle: slightly rounded butt, chamfered rectangular bar
    for x, shrink in ((x0, 0.6), (x0 + 0.004, 0.9), (x0 + 0.010, 1.0), (x_bolster, 1.0)):
        zc, hz = (zh0 + zh1) / 2.0, (zh1 - zh0) / 2.0 * shrink
        aa = a * shrink
        rings.append(_section(x, aa - 0.002, zc - hz, aa - 0.002, zc + hz, aa, 0.002, 0.002))
    # blade: edge at z = 0, spine falling to the tip over its last 45 %
    us = np.concatenate([np.linspace(0.0, 0.55, 3), np.linspace(0.6, 1.0, 9)])
    for u in us:
        x = x_blade + u * (length / 2.0 - x_blade)
        h = blade_height if u <= 0.55 else max(
            blade_height * np.sqrt(max(0.0, 1.0 - ((u - 0.55) / 0.45) ** 2)), 0.0015)
        rings.append(_section(x, 0.0001, 0.0, 0.0007, h, 0.001, min(0.004, 0.4 * h),
                              min(0.0003, 0.1 * h)))
    nh, nb = 4, len(us)  # handle and blade rings
    rings = [rings[0].mean(axis=0, keepdims=True), *rings, rings[-1].mean(axis=0, keepdims=True)]
    # pole -> butt, along the handle, the bolster (handle ring -> blade heel): handle; the rest
    g = _loft(rings, [0] * (1 + nh) + [1] * nb)
    last = len(rings) - 1
    g.hull_groups = [_rings_between(g, 0, nh), _rings_between(g, nh, nh + 1),
                     _rings_between(g, nh + 1, nh + 4), _rings_between(g, nh + 4, nh + 8),
                     _rings_between(g, nh + 8, last)]
    return _finish(name, g, ("handle", "blade"), mass, description, centre_xy=True)


def _build_screwdriver(name: str, mass: float, description: str, *, length: float,
                       handle_diameter: float, handle_length: float, shaft_diameter: float,
                       tip_length: float) -> ObjectModel:
    """Round handle (-x), thin shaft, conical tip (+x); lying with its axis along x."""
    rh, rs = handle_diameter / 2.0, shaft_diameter / 2.0
    x0 = -length / 2.0
    xh = x0 + handle_length
    xt = length / 2.0 - tip_length
    th = _thetas(N_AROUND // 2 + 8)
    # (x, radius, label of the segment ending here)
    prof = [(x0, 0.6 * rh, 0), (x0 + 0.004, 0.9 * rh, 0), (x0 + 0.010, rh, 0), (xh, rh, 0),
            (xh + 0.010, rs, 0), (xt, rs, 1), (length / 2.0 - 0.0005, 0.0007, 2)]
    rings = [np.array([[x0, 0.0, rh]])]
    rings += [_tube_ring(x, r, rh, th) for x, r, _ in prof]
    rings.append(np.array([[length / 2.0, 0.0, rh]]))
    labels = [lab for *_, lab in prof] + [2]
    g = _loft(rings, labels)
    g.hull_groups = [_rings_between(g, 0, 4), _rings_between(g, 4, 5), _rings_between(g, 5, 6),
                     _rings_between(g, 6, len(rings) - 1)]
    return _finish(name, g, ("handle", "shaft", "tip"), mass, description, centre_xy=True)


def _build_spatula(name: str, mass: float, description: str, *, length: float,
                   blade_length: float, blade_width: float, height: float) -> ObjectModel:
    """Flat blade on z = 0 at +x; the handle rises towards -x to the given overall height."""
    x0, x1 = -length / 2.0, length / 2.0
    xb = x1 - blade_length  # blade starts
    xn = xb - 0.02  # neck: handle width grows to the blade width
    t_blade, t_handle, w_handle = 0.003, 0.008, 0.024
    rings = []

    def handle_section(x: float, w: float) -> _ARRAY:
        u = (xn - x) / (xn - x0)  # 0 at the neck, 1 at the butt
        zb = u * (height - t_handle)
        return _section(x, w / 2.0 - 0.002, zb, w / 2.0 - 0.002, zb + t_handle, w / 2.0,
                        0.002, 0.002)

    nh, nb = 6, 4
    for x in np.linspace(x0, xn, nh):
        rings.append(handle_section(x, w_handle))
    bw = blade_width / 2.0
    for x in np.linspace(xb, x1, nb):
        rings.append(_section(x, bw - 0.0005, 0.0, bw - 0.0005, t_blade, bw, 0.0005, 0.0005))
    rings = [rings[0].mean(axis=0, keepdims=True), *rings, rings[-1].mean(axis=0, keepdims=True)]
    # pole -> butt, the handle and the neck (last handle ring -> first blade ring): handle
    g = _loft(rings, [0] * (1 + nh) + [1] * nb)
    last = len(rings) - 1
    g.hull_groups = [_rings_between(g, i, i + 1) for i in range(1, nh + 1)]
    g.hull_groups.append(_rings_between(g, nh + 1, last))
    return _finish(name, g, ("handle", "blade"), mass, description, centre_xy=True)


MIDDLE_SHARE = 0.25
"""Share of the banana's arc (in ring parameter u) that is its ``middle`` part, about u = ½."""


def _build_banana(name: str, mass: float, description: str, *, length: float, diameter: float,
                  curvature: float) -> ObjectModel:
    """A tapered tube along a circular arc in the table plane (bulging to +y); stem at -x.

    ``curvature`` is the arc's sagitta (m) over its chord.
    """
    r_max, r_stem, r_tip = diameter / 2.0, 0.006, 0.004
    th = _thetas(N_AROUND // 2)
    chord = length - 2.0 * r_stem
    for _ in range(3):  # the end discs are tilted; fit the chord so the x extent is `length`
        rc = (chord**2 / 4.0 + curvature**2) / (2.0 * curvature)
        psi0 = np.arcsin(chord / (2.0 * rc))
        chord = length - (r_stem + r_tip) * np.sin(psi0)
    us = np.linspace(0.0, 1.0, 25)
    rings, seg = [], []
    for u in us:
        psi = psi0 * (2.0 * u - 1.0)
        c = np.array([rc * np.sin(psi), rc * np.cos(psi) - rc * np.cos(psi0)])
        nrm = np.array([np.sin(psi), np.cos(psi), 0.0])
        r_end = r_stem + (r_tip - r_stem) * u
        r = r_end + (r_max - r_end) * np.sqrt(max(0.0, 1.0 - (2.0 * u - 1.0) ** 4))
        ring = (np.array([c[0], c[1], r]) + r * np.cos(th)[:, None] * nrm
                + r * np.sin(th)[:, None] * np.array([0.0, 0.0, 1.0]))
        rings.append(ring)
        seg.append(0 if u <= 0.1 else (2 if u >= 0.9 else 1))
    # the faces between two rings whose middle lies within the central quarter: the middle
    for i in range(1, len(us)):
        if abs(0.5 * (us[i - 1] + us[i]) - 0.5) < 0.5 * MIDDLE_SHARE:
            seg[i] = 3
    pole0 = rings[0].mean(axis=0, keepdims=True)
    pole1 = rings[-1].mean(axis=0, keepdims=True)
    rings = [pole0, *rings, pole1]
    seg = [0, *seg[1:], 2]
    g = _loft(rings, seg)
    g.hull_groups = [_rings_between(g, i, min(i + 4, len(rings) - 1))
                     for i in range(0, len(rings) - 1, 4)]
    return _finish(name, g, ("stem", "body", "tip", "middle"), mass, description,
                   centre_xy=True)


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
    "cup": _spec(_build_cup, 0.030, "065", (None, 0.080, 0.070),
                 "tapered cup modelled on the mid-size YCB 065 cups, with a handle at +x",
                 top_diameter=0.080, bottom_diameter=0.060, height=0.070, wall=0.003,
                 handle=True),
    "mug": _spec(_build_cup, 0.118, "025", (0.117, 0.090, 0.081),
                 "YCB 025 mug: straight thin-walled cylinder with a handle at +x",
                 top_diameter=0.090, bottom_diameter=0.090, height=0.081, wall=0.004,
                 handle=True, handle_reach=0.023, handle_width=0.014, handle_thickness=0.010),
    "bowl": _spec(_build_bowl, 0.147, "024", (0.159, 0.159, 0.053), "YCB 024 bowl",
                  diameter=0.159, height=0.053, foot_diameter=0.070, wall=0.004, lip=0.015),
    "plate": _spec(_build_plate, 0.279, "029", (0.258, 0.258, 0.024), "YCB 029 plate",
                   diameter=0.258, height=0.024, foot_diameter=0.160, wall=0.004),
    "large_can": _spec(_build_can, 0.414, "002", (0.102, 0.102, 0.139),
                       "YCB 002 master chef (coffee) can", diameter=0.102, height=0.139),
    "small_can": _spec(_build_can, 0.349, "005", (0.066, 0.066, 0.101),
                       "YCB 005 tomato soup can", diameter=0.066, height=0.101),
    "tuna_can": _spec(_build_can, 0.171, "007", (0.085, 0.085, 0.033), "YCB 007 tuna fish can",
                      diameter=0.085, height=0.033),
    "bottle": _spec(_build_bottle, 0.300, "", (0.065, 0.065, 0.205),
                    "generic 500 ml bottle, closed (opening = mouth disc), not YCB",
                    diameter=0.065, height=0.205, neck_diameter=0.028, neck_height=0.030),
    "mustard_bottle": _spec(_build_mustard, 0.603, "006", (0.095, 0.058, 0.190),
                            "YCB 006 mustard bottle (elliptical body, cap with nozzle)",
                            length=0.095, width=0.058, height=0.190),
    "wooden_block": _spec(_build_box, 0.729, "036", (0.200, 0.085, 0.085),
                          "YCB 036 wood block, lying along x",
                          length=0.200, width=0.085, height=0.085),
    "box": _spec(_build_box, 0.250, "", (0.200, 0.120, 0.080), "generic cardboard box",
                 length=0.200, width=0.120, height=0.080),
    "cracker_box": _spec(_build_box, 0.411, "003", (0.158, 0.060, 0.210),
                         "YCB 003 cracker box, upright", length=0.158, width=0.060,
                         height=0.210),
    "sugar_box": _spec(_build_box, 0.514, "004", (0.089, 0.038, 0.175),
                       "YCB 004 sugar box, upright", length=0.089, width=0.038, height=0.175),
    "pudding_box": _spec(_build_box, 0.187, "008", (0.110, 0.089, 0.035),
                         "YCB 008 pudding box, lying flat", length=0.110, width=0.089,
                         height=0.035),
    "gelatin_box": _spec(_build_box, 0.097, "009", (0.085, 0.073, 0.028),
                         "YCB 009 gelatin box, lying flat", length=0.085, width=0.073,
                         height=0.028),
    "sponge": _spec(_build_slab, 0.0062, "026", (0.114, 0.072, 0.014),
                    "YCB 026 sponge; its bottom is the wiping face",
                    length=0.114, width=0.072, height=0.014),
    "cutting_board": _spec(_build_slab, 0.500, "", (0.300, 0.200, 0.015),
                           "wooden cutting board, not YCB", length=0.300, width=0.200,
                           height=0.015),
    "banana": _spec(_build_banana, 0.066, "011", (0.190, None, 0.036),
                    "YCB 011 banana lying on its side, curving to +y, stem at -x",
                    length=0.190, diameter=0.036, curvature=0.035),
    "knife": _spec(_build_knife, 0.031, "032", (0.215, 0.014, 0.020),
                   "YCB 032 table knife standing on its edge, tip at +x",
                   length=0.215, handle_length=0.090, blade_height=0.020, thickness=0.014),
    "screwdriver": _spec(_build_screwdriver, 0.097, "043", (0.215, 0.031, 0.031),
                         "YCB 043 phillips screwdriver, tip at +x",
                         length=0.215, handle_diameter=0.031, handle_length=0.095,
                         shaft_diameter=0.006, tip_length=0.015),
    "spatula": _spec(_build_spatula, 0.0515, "033", (0.350, 0.083, 0.035),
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


# --------------------------------------------------------------------------------------------
# User meshes
# --------------------------------------------------------------------------------------------

_LABEL_FORMATS = ".json ({part name: [face indices]}) or .npy (one integer part index per face)"


def load_object(mesh_path: str | Path, part_label_path: str | Path, *, name: str | None = None,
                part_names: Sequence[str] | None = None, mass: float | None = None,
                density: float = 500.0) -> ObjectModel:
    """Load a user's mesh and its per-face part labels (formats in the module docstring).

    Faces are kept in file order, so face ``i`` of the file carries label ``i``. ``mass``
    defaults to ``density`` × the enclosed volume (the convex hull's if the mesh is not closed).
    The collision approximation is the mesh's convex hull.

    Raises:
        ValueError: unknown label format, label count ≠ face count, faces missing or listed
            twice, indices out of range, or a mesh file without faces.
    """
    mesh_path, part_label_path = Path(mesh_path), Path(part_label_path)
    mesh = trimesh.load(mesh_path, force="mesh", process=False)
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{mesh_path}: no triangle mesh found")
    mesh.merge_vertices()  # joins duplicated corners (STL); keeps faces and their order
    n_faces = len(mesh.faces)
    names, labels = _read_part_labels(part_label_path, n_faces, part_names)
    hull = mesh.convex_hull
    if mass is None:
        vol = mesh.volume if mesh.is_watertight and mesh.volume > 0 else hull.volume
        mass = density * float(vol)
    return ObjectModel(
        name=name or mesh_path.stem, mesh=mesh, part_names=names, face_part=labels, mass=mass,
        collision=(hull,), description=f"loaded from {mesh_path.name}",
    )


def _read_part_labels(path: Path, n_faces: int, part_names: Sequence[str] | None
                      ) -> tuple[tuple[str, ...], _ARRAY]:
    suffix = path.suffix.lower()
    if suffix == ".json":
        with open(path) as f:
            data = json.load(f)
        if not isinstance(data, dict) or not data:
            raise ValueError(f"{path}: expected a JSON object {{part name: [face indices]}}")
        names = tuple(str(k) for k in data)
        labels = np.full(n_faces, -1, dtype=np.int64)
        for i, (part, faces) in enumerate(data.items()):
            idx = np.asarray(faces)
            if idx.ndim != 1 or (idx.size and not np.issubdtype(idx.dtype, np.integer)):
                raise ValueError(f"{path}: part {part!r} must list integer face indices")
            idx = idx.astype(np.int64)
            bad = idx[(idx < 0) | (idx >= n_faces)]
            if bad.size:
                raise ValueError(
                    f"{path}: part {part!r} lists face {int(bad[0])}, but the mesh has "
                    f"{n_faces} faces (valid: 0..{n_faces - 1})"
                )
            twice = idx[labels[idx] >= 0]
            if twice.size or len(np.unique(idx)) != len(idx):
                f0 = int(twice[0]) if twice.size else int(idx[np.argmax(np.bincount(idx))])
                raise ValueError(f"{path}: face {f0} is listed more than once")
            labels[idx] = i
        missing = np.flatnonzero(labels < 0)
        if missing.size:
            raise ValueError(
                f"{path}: {missing.size} of the mesh's {n_faces} faces have no part "
                f"(first: {missing[:5].tolist()})"
            )
        if part_names is not None and tuple(part_names) != names:
            raise ValueError(f"{path}: part names {names} differ from part_names={part_names}")
        return names, labels
    if suffix == ".npy":
        arr = np.load(path, allow_pickle=False)
        if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(
                f"{path}: expected a 1-D integer array of part indices, got shape "
                f"{arr.shape} and dtype {arr.dtype}"
            )
        if len(arr) != n_faces:
            raise ValueError(f"{path}: {len(arr)} part labels for a mesh with {n_faces} faces")
        if arr.size and arr.min() < 0:
            raise ValueError(f"{path}: part indices must be non-negative")
        n_parts = int(arr.max()) + 1
        names = (tuple(part_names) if part_names is not None
                 else tuple(f"part_{i}" for i in range(n_parts)))
        if len(names) < n_parts:
            raise ValueError(f"{path}: labels go up to {n_parts - 1} but only {len(names)} "
                             f"part names were given")
        return names, arr.astype(np.int64)
    raise ValueError(f"{path}: unsupported part-label format {suffix!r}; use {_LABEL_FORMATS}")


def save_object(model: ObjectModel, mesh_path: str | Path, part_label_path: str | Path) -> None:
    """Write ``model``'s mesh (format from the suffix, e.g. .ply/.obj/.stl) and part labels
    (.json or .npy) so that `load_object` reads them back."""
    part_label_path = Path(part_label_path)
    suffix = part_label_path.suffix.lower()
    if suffix not in (".json", ".npy"):
        raise ValueError(f"{part_label_path}: unsupported part-label format {suffix!r}; "
                         f"use {_LABEL_FORMATS}")
    model.mesh.export(Path(mesh_path))
    if suffix == ".json":
        data = {name: np.flatnonzero(model.face_part == i).tolist()
                for i, name in enumerate(model.part_names)}
        part_label_path.write_text(json.dumps(data))
    else:
        np.save(part_label_path, model.face_part)

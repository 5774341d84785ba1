"""Procedural meshes of the catalogue's objects: lofts through rings of vertices, one builder
per kind of object (all lengths in metres; conventions in :mod:`skillprior.sim.world.objects`).

A builder is ``build_<kind>(name, mass, description, **size) -> ObjectModel``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

import numpy as np
import trimesh

from skillprior.sim.world.object_model import ObjectModel

N_AROUND = 32  # vertices around a round cross-section
_ARRAY = np.ndarray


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


def build_box(name: str, mass: float, description: str, *, length: float, width: float,
               height: float) -> ObjectModel:
    # part indices follow _BOX_PARTS; side cells are +y, -x, -y, +x
    g = _box_geometry(length, width, height, side_labels=[4, 3, 5, 2], bottom=0, top=1)
    return _finish(name, g, _BOX_PARTS, mass, description, centre_xy=True, convex=True)


def build_slab(name: str, mass: float, description: str, *, length: float, width: float,
                height: float) -> ObjectModel:
    """A box whose four sides form one part: parts bottom, top, sides."""
    g = _box_geometry(length, width, height, side_labels=[2, 2, 2, 2], bottom=0, top=1)
    return _finish(name, g, ("bottom", "top", "sides"), mass, description, centre_xy=True,
                   convex=True)


def build_can(name: str, mass: float, description: str, *, diameter: float,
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


def build_bowl_like(name: str, mass: float, description: str, part_names: Sequence[str], *,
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


def build_bowl(name: str, mass: float, description: str, **size: float) -> ObjectModel:
    return build_bowl_like(name, mass, description,
                            ("bottom", "outside", "outer_lip", "rim", "inner_lip", "inside"),
                            **size)


def build_plate(name: str, mass: float, description: str, **size: float) -> ObjectModel:
    return build_bowl_like(name, mass, description, ("bottom", "underside", "rim", "top"),
                            **size)


def build_cup(name: str, mass: float, description: str, *, top_diameter: float,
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


def build_bottle(name: str, mass: float, description: str, *, diameter: float, height: float,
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


def build_mustard(name: str, mass: float, description: str, *, length: float, width: float,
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


def build_knife(name: str, mass: float, description: str, *, length: float, handle_length: float,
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


def build_screwdriver(name: str, mass: float, description: str, *, length: float,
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


def build_spatula(name: str, mass: float, description: str, *, length: float,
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


def build_banana(name: str, mass: float, description: str, *, length: float, diameter: float,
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

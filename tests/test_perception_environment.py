"""Thin structures' edge normals and the static environment (the table) as a partner."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh

from skillprior.perception.environment import box_surface, environment_clouds
from skillprior.perception.interactions import interacting_points
from skillprior.perception.local_features import edge_normals
from skillprior.perception.part_iou import per_part_iou
from skillprior.perception.part_sets import PartConfig, PerceptionWarning
from skillprior.perception.parts import extract_parts

TABLE_Z = 0.70
BOX = (0.2, 0.12, 0.08)
TOP, BOTTOM, XPOS, XNEG, YPOS, YNEG = range(6)
HANDLE, BLADE = 0, 1


def _extract(objs, t, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PerceptionWarning)
        return extract_parts(objs, t, **kw)


def _box_cloud(extents=BOX, n=1500, seed=0, voxel=0.005):
    """A box resting on z = 0 like a fused model: dense surface samples averaged per ``voxel``
    (None: ``n`` random samples), exact normals, labels by face."""
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation((0, 0, extents[2] / 2))
    dense = n if voxel is None else 40 * int(mesh.area / voxel**2)
    p, face = trimesh.sample.sample_surface(mesh, dense, seed=seed)
    nrm = np.asarray(mesh.face_normals[face])
    if voxel is not None:  # one point per voxel and face (the mean of its samples)
        keys = np.c_[np.floor(p / voxel), face // 2]
        _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        sums = np.zeros((first.size, 3))
        np.add.at(sums, inverse.reshape(-1), p)
        p = sums / np.bincount(inverse.reshape(-1))[:, None]
        nrm = nrm[first]
    lab = np.full(len(p), -1)
    for i, (axis, sign) in enumerate([(2, 1), (2, -1), (0, 1), (0, -1), (1, 1), (1, -1)]):
        lab[sign * nrm[:, axis] > 0.9] = i
    return {"points": np.asarray(p), "normals": nrm, "gt_part": lab}


def _knife_cloud(voxel=0.005):
    """A knife like a fused 5 mm-voxel model: a 2 cm thick handle (a sampled box) and a 1 mm
    blade as one sheet of points in the x-z plane (edge at z = 0, tip at +x), normals +-y."""
    handle = _box_cloud((0.09, 0.014, 0.02), seed=5)
    handle["points"] = handle["points"] + [-0.045, 0.0, 0.0]
    xs = np.arange(0.0, 0.12 + 1e-9, voxel)
    zs = np.arange(0.0, 0.02 + 1e-9, voxel)
    gx, gz = np.meshgrid(xs, zs, indexing="ij")
    side = np.where((np.arange(gx.size) % 2) == 0, 1.0, -1.0)  # both faces seen, voxels mixed
    blade = np.c_[gx.ravel(), 0.0003 * side, gz.ravel()]
    points = np.concatenate([handle["points"], blade])
    normals = np.concatenate([handle["normals"], np.c_[0 * side, side, 0 * side]])
    gt = np.r_[np.full(len(handle["points"]), HANDLE), np.full(len(blade), BLADE)]
    return {"points": points, "normals": normals, "gt_part": gt}


def _table(faces=("+z",)):
    pts, nrm = box_surface((0.6, 0.0, TABLE_Z - 0.35), (0.8, 1.2, 0.7), faces)
    return {"table": {"points": pts, "normals": nrm}}


def _pose(rot: np.ndarray, trans) -> np.ndarray:
    """(7,) xyz + wxyz of a rotation about x by angle ``rot`` (rad)."""
    return np.r_[trans, np.cos(rot / 2), np.sin(rot / 2), 0.0, 0.0]


def tilt_demo(hz: float = 10.0):
    """A box tipped by 90 deg about its bottom edge on its -y side onto that side (3 s), then
    resting (1 s): the supporting surface at the end is the former -y face."""
    t = np.arange(0.0, 4.0 + 1e-9, 1.0 / hz)
    s = np.clip(t / 3.0, 0, 1)
    angle = 0.5 * np.pi * s**2 * (3 - 2 * s)  # about +x: the -y face turns down
    pivot = np.array([0.6, 0.0 - BOX[1] / 2, TABLE_Z])
    poses = []
    for a in angle:
        c, s = np.cos(a), np.sin(a)
        R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
        origin = pivot + R @ (np.array([0.6, 0.0, TABLE_Z]) - pivot)  # box frame at its bottom
        poses.append(_pose(a, origin))
    box = {**_box_cloud(), "pose": np.array(poses), "time": t}
    far = {**_box_cloud((0.06, 0.06, 0.1), seed=3), "time": t,
           "pose": np.tile(np.r_[0.6, -0.35, TABLE_Z, 1.0, 0, 0, 0], (t.size, 1))}
    return {"box": box, "far": far}, t


def cut_demo(hz: float = 10.0):
    """The knife, blade down, lowered onto a small box's top over 3 s (its edge 1 mm above)."""
    t = np.arange(0.0, 3.0 + 1e-9, 1.0 / hz)
    target_top = TABLE_Z + 0.03
    z = target_top + 0.001 + 0.10 * (1 - t / 3.0)
    knife = {**_knife_cloud(), "time": t,
             "pose": np.c_[np.full(t.size, 0.54), np.zeros(t.size), z,
                           np.tile([1.0, 0, 0, 0], (t.size, 1))]}
    target = {**_box_cloud((0.06, 0.06, 0.03), seed=2), "time": t,
              "pose": np.tile(np.r_[0.6, 0.0, TABLE_Z, 1.0, 0, 0, 0], (t.size, 1))}
    return {"knife": knife, "target": target}, t


# --------------------------------------------------------------------------------------------
# edge normals


def test_thin_blade_has_downward_normals_on_its_edge():
    k = _knife_cloud()
    e = edge_normals(k["points"])
    p = k["points"]
    blade = k["gt_part"] == BLADE
    away = blade & (p[:, 0] > 0.02) & (p[:, 0] < 0.11)  # off the handle and the tip
    edge = away & (p[:, 2] < 1e-9)
    spine = away & (p[:, 2] > 0.02 - 1e-9)
    middle = away & (np.abs(p[:, 2] - 0.01) < 1e-9)
    assert edge.sum() >= 15
    assert np.all(e[edge, 2] < -0.95)  # the cutting edge faces down
    assert np.all(e[spine, 2] > 0.95)  # the spine up
    assert not np.any(e[middle]) and not np.any(e[k["gt_part"] == HANDLE])
    tip = blade & (p[:, 0] > 0.12 - 1e-9) & (np.abs(p[:, 2] - 0.01) < 1e-9)
    assert np.all(e[tip, 0] > 0.95)
    # unit where set, zero elsewhere
    n = np.linalg.norm(e, axis=1)
    assert np.allclose(n[n > 0], 1.0)


def test_closed_surfaces_and_rods():
    # a closed box: every edge joins two faces, so no edge normal anywhere
    assert not np.any(edge_normals(_box_cloud()["points"]))
    assert np.any(edge_normals(_box_cloud(voxel=None)["points"]))  # sparse: centroid noise
    # a thin rod (a screwdriver's shaft): its end points along the axis
    x = np.repeat(np.arange(0.0, 0.1 + 1e-9, 0.005), 4)  # slices 5 mm apart, 3 mm across
    a = np.tile(np.arange(4) * np.pi / 2, x.size // 4)
    rod = np.c_[x, 0.0015 * np.cos(a), 0.0015 * np.sin(a)]
    e = edge_normals(rod)
    assert np.all(e[x > 0.1 - 1e-9, 0] > 0.99) and np.all(e[x < 1e-9, 0] < -0.99)
    assert not np.any(e[(x > 0.02) & (x < 0.08)])
    with pytest.raises(ValueError):
        edge_normals(rod, radius=0.0)


def test_interaction_through_an_edge_normal():
    rng = np.random.default_rng(0)
    top = np.c_[rng.uniform(0, 0.1, (200, 2)), np.zeros(200)]  # a face, normals +z
    up = np.tile([0, 0, 1.0], (200, 1))
    edge = np.c_[np.linspace(0, 0.1, 20), np.full(20, 0.05), np.full(20, 0.01)]  # a blade edge
    side = np.tile([0, 1.0, 0], (20, 1))  # the blade's own normals: across
    down = np.tile([0, 0, -1.0], (20, 1))
    assert not interacting_points(edge, side, top, up).any()
    assert interacting_points(edge, side, top, up, edges_a=down).all()
    assert interacting_points(top, up, edge, side, edges_b=down).sum() > 20  # symmetric
    assert not interacting_points(edge, side, top, up, edges_a=np.zeros((20, 3))).any()


def test_knife_blade_found_through_its_edge():
    objs, t = cut_demo()
    off = _extract(objs, t, config=PartConfig(edge_normals=False))
    assert not off["knife"].interacted  # side normals across the blade oppose nothing
    parts = _extract(objs, t)
    knife = parts["knife"]
    assert knife.interacted and knife.interacts_with == ("target",) and knife.n_parts == 1
    gt = objs["knife"]["gt_part"]
    assert per_part_iou(knife.masks, gt, knife.interacting) == {BLADE: pytest.approx(
        per_part_iou(knife.masks, gt, [BLADE])[BLADE])}
    assert per_part_iou(knife.masks, gt, [BLADE])[BLADE] > 0.7
    target = parts["target"]
    assert per_part_iou(target.masks, objs["target"]["gt_part"], [TOP])[TOP] > 0.5


# --------------------------------------------------------------------------------------------
# the environment


def test_box_surface_and_environment_clouds():
    pts, nrm = box_surface((0, 0, 0), (0.1, 0.2, 0.3), ("+z", "-x"), spacing=0.01)
    top = nrm[:, 2] > 0.5
    assert np.allclose(pts[top, 2], 0.15) and np.allclose(nrm[~top], [-1, 0, 0])
    assert top.sum() == 11 * 21
    assert pts[top, 0].min() == pytest.approx(-0.05) and pts[top, 1].max() == pytest.approx(0.1)
    spec = {"table": {"shape": "box", "frame": "base_link", "centre": [0.85, 0.0, 0.3],
                      "size": [0.8, 1.2, 0.7], "faces": ["+z"]}}
    clouds = environment_clouds(spec)
    assert set(clouds) == {"table"} and np.allclose(clouds["table"]["points"][:, 2], 0.65)
    assert environment_clouds(None) == {}
    with pytest.raises(ValueError, match="unknown shape"):
        environment_clouds({"t": {"shape": "sphere", "centre": [0, 0, 0], "size": [1, 1, 1]}})
    with pytest.raises(ValueError, match="unknown face"):
        box_surface((0, 0, 0), (1, 1, 1), ("+w",))
    with pytest.raises(ValueError, match="positive size"):
        box_surface((0, 0, 0), (1, 0, 1))


def test_table_gives_the_supporting_surface_at_the_end():
    """Synthetic tilt: the part is the face the box ends on, not the bottom it stood on."""
    objs, t = tilt_demo()
    gt = objs["box"]["gt_part"]
    alone = _extract(objs, t)
    assert not alone["box"].interacted  # no object touches it: the table is needed
    parts = _extract(objs, t, environment=_table())
    assert set(parts) == {"box", "far"}  # the table gets no parts
    box = parts["box"]
    assert box.interacts_with == ("table",) and box.n_parts == 1
    ious = per_part_iou(box.masks, gt, box.interacting)
    assert set(ious) == {YNEG} and ious[YNEG] > 0.8
    assert not parts["far"].interacted  # standing on the table all along: its resting support
    # the box's own resting support, its bottom, counts once the first frame is not excluded
    keep = _extract(objs, t, environment=_table(),
                    config=PartConfig(ignore_resting_contact=False))
    assert set(per_part_iou(keep["box"].masks, gt, keep["box"].interacting)) == {BOTTOM, YNEG}
    assert keep["far"].interacted and keep["box"].n_parts == 2


def test_environment_bad_input():
    objs, t = tilt_demo()
    table = _table()["table"]
    with pytest.raises(ValueError, match="name of an object"):
        _extract(objs, t, environment={"box": table})
    with pytest.raises(ValueError, match="one shape"):
        _extract(objs, t, environment={"table": {"points": table["points"],
                                                 "normals": table["normals"][:5]}})
    with pytest.raises(ValueError, match="zero length"):
        _extract(objs, t, environment={"table": {"points": table["points"],
                                                 "normals": 0 * table["normals"]}})
    with pytest.raises(ValueError, match="mapping"):
        _extract(objs, t, environment=[table])

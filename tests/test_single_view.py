"""Single-view models by extrusion: a box seen from one view gives the box's footprint.

The seen surface comes from trimesh's ray casting (first hits of rays from the head camera's
position, noise-free) and, in the last test, from a SAPIEN rendering with the Kinect noise model
and the table-top segmentation. The references are the meshes' own footprints and surfaces and,
for the view-direction sweep, the box's shadow cast from the camera (closed form).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

from skillprior.perception.single_view import BOTTOM, SEEN, SIDE, ExtrusionConfig, extrude

TABLE_Z = 0.65
PLANE = np.array([0.0, 0.0, 1.0, -TABLE_Z])
CAMERA = np.array([0.09, 0.0, 1.34])  # the head Kinect's optical centre in the default scene
BOX_SIZE = (0.16, 0.10, 0.08)
YAW = 0.3


def standing_pose(mesh: trimesh.Trimesh, x: float, y: float, yaw: float = 0.0) -> np.ndarray:
    T = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])
    T[:3, 3] = [x, y, TABLE_Z - mesh.vertices[:, 2].min()]
    return T


def standing(mesh: trimesh.Trimesh, x: float, y: float, yaw: float = 0.0) -> trimesh.Trimesh:
    m = mesh.copy()
    m.apply_transform(standing_pose(mesh, x, y, yaw))
    return m


def seen_points(mesh: trimesh.Trimesh, camera=CAMERA, step: float = 0.002) -> np.ndarray:
    """First hits of rays from ``camera`` through a grid (``step`` apart) over the mesh."""
    lo, hi = mesh.bounds
    gx, gy, gz = (np.arange(lo[i] - 0.01, hi[i] + 0.01, step) for i in range(3))
    # aim at the box's bounding faces that face the camera
    targets = np.concatenate([
        np.stack(np.meshgrid(gx, gy, [hi[2]]), -1).reshape(-1, 3),
        np.stack(np.meshgrid([lo[0]], gy, gz), -1).reshape(-1, 3),
        np.stack(np.meshgrid(gx, [lo[1], hi[1]], gz), -1).reshape(-1, 3)])
    dirs = targets - camera
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    return first_hits(mesh, np.asarray(camera, float), dirs)


def first_hits(mesh: trimesh.Trimesh, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """(R', 3) nearest intersections of rays (origin, dirs (R, 3)) with the mesh's triangles
    (Möller–Trumbore), for the rays that hit."""
    tri = mesh.triangles  # (F, 3, 3)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    best = np.full(len(dirs), np.inf)
    for a in range(0, len(dirs), 2000):
        d = dirs[a:a + 2000, None, :]  # (r, 1, 3)
        p = np.cross(d, e2[None])  # (r, F, 3)
        det = np.einsum("rfi,fi->rf", p, e1)
        inv = np.divide(1.0, det, out=np.zeros_like(det), where=np.abs(det) > 1e-12)
        s = origin - tri[:, 0]  # (F, 3)
        u = np.einsum("rfi,fi->rf", p, s) * inv
        q = np.cross(s, e1)  # (F, 3)
        v = np.einsum("ri,fi->rf", d[:, 0], q) * inv
        t = np.einsum("fi,fi->f", q, e2)[None] * inv
        ok = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
        best[a:a + 2000] = np.where(ok, t, np.inf).min(axis=1)
    hit = np.isfinite(best)
    return origin + best[hit, None] * dirs[hit]


def box_surface_distance(points: np.ndarray, pose: np.ndarray, size) -> np.ndarray:
    """(P,) distance of each point to the surface of the box ``size`` at ``pose``."""
    local = (points - pose[:3, 3]) @ pose[:3, :3]
    half = np.asarray(size, float) / 2
    q = np.abs(local) - half
    outside = np.linalg.norm(np.maximum(q, 0), axis=1)
    inside = np.minimum(q.max(axis=1), 0)
    return np.abs(outside + inside)


def footprint_extent(model, yaw: float, centre) -> np.ndarray:
    """(2,) extent of the model's footprint cells' centres along the box's own x and y axes
    (the cells that overlap a footprint have their centres within about half a cell of it)."""
    c, s = math.cos(yaw), math.sin(yaw)
    xy = model.footprint[:, :2] - np.asarray(centre)[:2]
    local = xy @ np.array([[c, -s], [s, c]])
    return np.ptp(local, axis=0)


@pytest.fixture(scope="module")
def box():
    base = trimesh.creation.box(BOX_SIZE)
    pose = standing_pose(base, 0.70, -0.05, YAW)
    mesh = base.copy()
    mesh.apply_transform(pose)
    return mesh, seen_points(mesh), pose


def test_a_box_extruded_down_has_the_box_footprint_and_surface(box):
    mesh, seen, pose = box
    model = extrude(seen, CAMERA, PLANE)
    area = BOX_SIZE[0] * BOX_SIZE[1]
    assert model.footprint_area == pytest.approx(area, rel=0.05)
    ext = footprint_extent(model, YAW, mesh.centroid)
    assert np.allclose(ext, BOX_SIZE[:2], atol=0.01), ext
    # the model's points lie on the box's surface (within a voxel) ...
    dist = box_surface_distance(model.points, pose, BOX_SIZE)
    assert np.percentile(dist, 99) < 0.005
    # ... and cover all of it, the hidden faces and the bottom included
    surface, _ = trimesh.sample.sample_surface(mesh, 4000, seed=0)
    from scipy.spatial import cKDTree

    gap = cKDTree(model.points).query(surface)[0]
    assert np.percentile(gap, 99) < 0.006
    # normals: down at the bottom, outward and horizontal on the sides
    assert np.allclose(model.normals[model.kind == BOTTOM], [0, 0, -1])
    side = model.kind == SIDE
    assert np.abs(model.normals[side, 2]).max() < 1e-9
    outward = np.einsum("ij,ij->i", model.normals[side], model.points[side] - mesh.centroid)
    assert np.mean(outward > 0) > 0.98
    seen_n = model.normals[model.kind == SEEN]
    assert np.all(np.einsum("ij,ij->i", seen_n, CAMERA - model.points[model.kind == SEEN]) > 0)
    assert np.allclose(np.linalg.norm(model.normals, axis=1), 1.0)


def test_the_view_direction_sweep_fills_the_shadow(box):
    """Swept along the camera rays the footprint is the box's plus its top's shadow: the 2D
    hull of the bottom rectangle and of the top rectangle projected from the camera."""
    mesh, seen, _ = box
    model = extrude(seen, CAMERA, PLANE, ExtrusionConfig(direction="view"))
    corners = mesh.vertices
    top = corners[corners[:, 2] > TABLE_Z + 0.01]
    s = (CAMERA[2] - TABLE_Z) / (CAMERA[2] - top[:, 2])
    shadow = CAMERA + s[:, None] * (top - CAMERA)
    bottom = corners[corners[:, 2] < TABLE_Z + 0.01]
    expected = ConvexHull(np.concatenate([bottom, shadow])[:, :2]).volume
    assert expected > 1.5 * BOX_SIZE[0] * BOX_SIZE[1]
    assert model.footprint_area == pytest.approx(expected, rel=0.07)


def test_a_cylinder_extruded_down_has_a_disc_footprint():
    mesh = standing(trimesh.creation.cylinder(radius=0.04, height=0.15, sections=64), 0.75, 0.2)
    model = extrude(seen_points(mesh), CAMERA, PLANE)
    assert model.footprint_area == pytest.approx(math.pi * 0.04**2, rel=0.08)
    top = model.points[:, 2].max()
    assert top == pytest.approx(TABLE_Z + 0.15, abs=0.003)


@pytest.fixture(scope="module")
def rendered_box():
    from skillprior.perception.kinect import KinectNoise, apply_noise
    from skillprior.perception.segmentation import segment_table_top
    from skillprior.sim.teach.demonstrator import TUCKED_RIGHT_ARM
    from skillprior.sim.world.scene import SceneObject, TableScene, place_on_table

    mesh = trimesh.creation.box(BOX_SIZE)
    scene = TableScene([SceneObject("box", mesh, place_on_table(mesh, 0.70, -0.05, YAW))],
                       joints=TUCKED_RIGHT_ARM)
    frame = apply_noise(scene.render(), KinectNoise(), np.random.default_rng(0))
    seg = segment_table_top(frame.points, frame.valid, rng=np.random.default_rng(0))
    assert seg.n_clusters == 1
    return frame, seg, scene.object_pose("box")


def test_a_rendered_noisy_box_gives_its_footprint(rendered_box):
    frame, seg, pose = rendered_box
    model = extrude(seg.cluster_points(frame.points, 0), frame.camera_origin, seg.plane)
    area = BOX_SIZE[0] * BOX_SIZE[1]
    assert model.footprint_area == pytest.approx(area, rel=0.10)
    ext = footprint_extent(model, YAW, pose[:3, 3])
    assert np.allclose(ext, BOX_SIZE[:2], atol=0.012), ext
    # in the box's own frame the model's bottom is at the box's bottom
    points, _ = model.in_frame(np.linalg.inv(pose))
    assert points[model.kind == BOTTOM, 2].mean() == pytest.approx(-BOX_SIZE[2] / 2, abs=0.003)


def test_bad_inputs_are_named():
    pts = np.random.default_rng(0).uniform(0.6, 0.7, (50, 3)) + np.array([0, 0, 0.1])
    with pytest.raises(ValueError, match="above the plane"):
        extrude(pts, [0, 0, 0.5], PLANE)
    with pytest.raises(ValueError, match="unit vector"):
        extrude(pts, CAMERA, [0, 0, 2.0, -1.3])
    with pytest.raises(ValueError, match="points above the table"):
        extrude(pts - np.array([0, 0, 0.2]), CAMERA, PLANE)
    with pytest.raises(ValueError, match="direction"):
        ExtrusionConfig(direction="sideways")


# --- thin objects: the extruded solid keeps both faces -------------------------------------

PLATE = (0.12, 0.08, 0.002)  # a 2 mm plate: thinner than ¾ of the 5 mm voxel


def nearest_seen(model, kind: int) -> tuple[np.ndarray, np.ndarray]:
    """(M,) distance from each point of ``kind`` to its nearest seen point and (M,) the cosine
    between their normals."""
    from scipy.spatial import cKDTree

    seen = model.kind == SEEN
    dist, j = cKDTree(model.points[seen]).query(model.points[model.kind == kind])
    cos = np.einsum("ij,ij->i", model.normals[model.kind == kind], model.normals[seen][j])
    return dist, cos


def test_a_thin_plate_seen_from_above_keeps_its_bottom_face():
    """A 2 mm plate: its bottom (normal −z) lies 2 mm under the seen top (normal +z), closer
    than ¾ voxel, but faces the other way, so it is a second face and stays: one bottom point
    per footprint cell, each under a seen point whose normal is antiparallel to its own."""
    mesh = standing(trimesh.creation.box(PLATE), 0.70, -0.05, YAW)
    model = extrude(seen_points(mesh), CAMERA, PLANE)
    bottom = model.kind == BOTTOM
    assert bottom.sum() == len(model.footprint)  # every footprint cell's bottom point is kept
    assert model.footprint_area == pytest.approx(PLATE[0] * PLATE[1], rel=0.08)
    dist, cos = nearest_seen(model, BOTTOM)
    assert np.median(dist) < 0.75 * 0.005  # the faces are closer than the old cut-off ...
    assert np.median(cos) < -0.99  # ... and antiparallel
    top = model.normals[model.kind == SEEN]
    assert np.mean(top[:, 2] > 0.9) > 0.9  # the seen face points up, the bottom down
    assert np.allclose(model.normals[bottom], [0, 0, -1])
    # in the plate's own frame the model has both faces: half its points up, half down
    up = model.normals[:, 2] > 0.9
    down = model.normals[:, 2] < -0.9
    assert 0.8 < down.sum() / up.sum() < 1.25


def test_a_standing_thin_plate_keeps_its_hidden_face():
    """A 2 mm wall standing on the table (x 0.699–0.701), its face towards the camera: the
    footprint is two cells deep, and the side column of its far edge (outward normal +x, away
    from the camera) stands at the far cells' centres, x = 0.7025, 3.5 mm behind the seen
    face. Those of its points within ¾ voxel of the seen face face the other way and stay (by
    distance alone all were dropped); no side point faces the camera (the seen face's own)."""
    base = trimesh.creation.box((0.002, 0.10, 0.06))
    mesh = standing(base, 0.70, 0.0)
    model = extrude(seen_points(mesh), CAMERA, PLANE)
    side = model.kind == SIDE
    towards = model.normals[side] @ np.array([-1.0, 0, 0]) > 0.7  # the seen face's way
    away = model.normals[side] @ np.array([1.0, 0, 0]) > 0.7
    dist, cos = nearest_seen(model, SIDE)
    assert away.sum() > 0.5 * (0.10 * 0.06) / 0.005**2  # the hidden face: about 240 points
    assert np.median(cos[away]) < -0.9
    assert (away & (dist < 0.75 * 0.005)).sum() >= 10
    assert towards.sum() == 0


def test_a_box_still_drops_the_side_and_bottom_points_a_seen_point_duplicates(box):
    """A thick box: no extruded point is within ¾ voxel of a seen point that faces its way, so
    the seen faces are not doubled; the hidden faces are all there (the first test)."""
    from scipy.spatial import cKDTree

    _, seen, pose = box
    model = extrude(seen, CAMERA, PLANE)
    is_seen = model.kind == SEEN
    tree = cKDTree(model.points[is_seen])
    for kind in (SIDE, BOTTOM):
        dist, cos = nearest_seen(model, kind)
        assert not np.any((dist < 0.75 * 0.005) & (cos >= -0.5))
        # every seen point within ¾ voxel, not only the nearest, faces the other way
        pts, nrm = model.points[model.kind == kind], model.normals[model.kind == kind]
        for i, near in enumerate(tree.query_ball_point(pts, 0.75 * 0.005)):
            assert np.all(model.normals[is_seen][near] @ nrm[i] < -0.5), (kind, i)
    # side points by the box face they lie on: the seen faces (towards the camera) have few
    local = (model.points - pose[:3, 3]) @ pose[:3, :3]
    face_x = np.abs(local[:, 0]) > BOX_SIZE[0] / 2 - 0.003
    towards = (local[:, 0] < 0) if (CAMERA - pose[:3, 3]) @ pose[:3, 0] < 0 else local[:, 0] > 0
    side = model.kind == SIDE
    near_side = (side & face_x & towards).sum()
    far_side = (side & face_x & ~towards).sum()
    assert far_side > 200 and near_side < 0.1 * far_side

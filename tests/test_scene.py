"""The SAPIEN tabletop scene and its head Kinect: geometry of rendered clouds, frames, PNG, errors.

These tests render (on the CPU through Mesa's lavapipe where there is no GPU). Without a Vulkan
device they fail with RendererUnavailableError, whose message says to run scripts/setup_system.sh.
The render's seconds are scripts/bench_render.py's.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
import sapien
import trimesh

from skillprior.data.frames import KinectSpec
from skillprior.point_clouds import estimate_normals, voxel_downsample
from skillprior.sim.world import render
from skillprior.sim.world.render import ObjectView, RendererUnavailableError, fuse_object_views
from skillprior.sim.world.scene import (
    DEFAULT_HEAD_TILT,
    FLOOR_BELOW_BASE,
    SceneObject,
    TableScene,
    TableSpec,
    place_on_table,
)

BOX_SIZE = np.array([0.20, 0.12, 0.08])
BOX_XY = np.array([0.70, 0.0])
TOL = 0.005  # 5 mm


@pytest.fixture(scope="module")
def box_scene():
    box = trimesh.creation.box(BOX_SIZE)
    cylinder = trimesh.creation.cylinder(radius=0.04, height=0.15, sections=48)
    objects = [
        SceneObject("box", box, place_on_table(box, *BOX_XY)),
        SceneObject("can", cylinder, place_on_table(cylinder, 0.65, 0.28), rgba=(0.8, 0.2, 0.2, 1)),
    ]
    scene = TableScene(objects)
    return scene, scene.render()


def test_box_cloud_matches_known_size(box_scene):
    scene, frame = box_scene
    cloud = scene.object_cloud("box", frame)
    assert len(cloud) > 2000
    extent = np.ptp(cloud, axis=0)
    # The camera sees the top face whole (full x and y extent) and the near (−x) side face.
    np.testing.assert_allclose(extent[:2], BOX_SIZE[:2], atol=TOL)
    top_z = TableSpec().top_z + BOX_SIZE[2]
    assert abs(cloud[:, 2].max() - top_z) < TOL
    top = cloud[cloud[:, 2] > top_z - 0.002]
    assert abs(np.median(top[:, 2]) - top_z) < 0.001
    # The near side face reaches down to the table.
    assert abs(cloud[:, 2].min() - TableSpec().top_z) < TOL


def test_cloud_is_in_base_link_frame(box_scene):
    scene, frame = box_scene
    cloud = scene.object_cloud("box", frame)
    # Every point lies on the box at its known pose in base_link (no frame mix-up, no offset).
    lo = np.r_[BOX_XY - BOX_SIZE[:2] / 2, TableSpec().top_z] - TOL
    hi = np.r_[BOX_XY + BOX_SIZE[:2] / 2, TableSpec().top_z + BOX_SIZE[2]] + TOL
    assert np.all((cloud >= lo) & (cloud <= hi))
    top = cloud[cloud[:, 2] > TableSpec().top_z + BOX_SIZE[2] - 0.002]
    centre = (top[:, :2].min(axis=0) + top[:, :2].max(axis=0)) / 2  # nearer parts have more pixels
    np.testing.assert_allclose(centre, BOX_XY, atol=0.003)
    # The table top is at its documented height, the floor below base_link by 0.051 m.
    table = frame.cloud(scene.table_id)
    assert abs(np.median(table[table[:, 2] > 0.5][:, 2]) - TableSpec().top_z) < 0.001
    assert FLOOR_BELOW_BASE == pytest.approx(0.051)
    np.testing.assert_allclose(scene.link_pose("base_link"), np.eye(4), atol=1e-5)


def test_camera_frame_follows_head(box_scene):
    scene, frame = box_scene
    T = frame.T_base_camera
    np.testing.assert_allclose(T, scene.camera_pose(), atol=1e-5)
    # Optical axis (camera z) pitched down by the head tilt; image x points to the robot's right.
    tilt = DEFAULT_HEAD_TILT
    np.testing.assert_allclose(T[:3, 2], [np.cos(tilt), 0, -np.sin(tilt)], atol=1e-4)
    np.testing.assert_allclose(T[:3, 0], [0, -1, 0], atol=1e-4)
    plate = scene.link_pose("head_plate_frame")
    np.testing.assert_allclose(
        T[:3, 3], plate[:3, :3] @ KinectSpec().mount_xyz + plate[:3, 3], atol=1e-4
    )
    # Pinhole model: re-projecting the cloud with K and T gives back the pixel grid.
    v, u = np.nonzero(frame.mask(scene.object_ids["box"]))
    p_cam = (frame.points[v, u] - T[:3, 3]) @ T[:3, :3]
    uv = p_cam @ frame.intrinsics.T
    uv = uv[:, :2] / uv[:, 2:]
    np.testing.assert_allclose(uv, np.c_[u, v] + 0.5, atol=0.05)
    np.testing.assert_allclose(p_cam[:, 2], frame.depth[v, u], atol=1e-5)
    assert frame.color.shape == (480, 640, 3) and frame.color.dtype == np.uint8


def test_object_model_in_object_frame(box_scene):
    scene, _ = box_scene
    pose = place_on_table(scene.objects[0].mesh, 0.75, -0.05, yaw=0.6)
    scene.set_object_pose("box", pose)
    try:
        one_view = scene.object_model("box")
        model = scene.object_model("box", head_views=((0.0, DEFAULT_HEAD_TILT), (0.5, 0.8)))
    finally:
        scene.set_object_pose("box", scene.objects[0].pose)
    half = BOX_SIZE / 2
    assert np.all(np.abs(model.points) <= half + 0.003)
    # Voxel-downsampled: one point per voxel (a voxel's mean stays inside it), far fewer points.
    keys = np.floor(model.points / model.voxel).astype(int)
    assert len(np.unique(keys, axis=0)) == len(model)
    assert len(model) < 0.5 * len(scene.object_cloud("box"))
    np.testing.assert_allclose(np.linalg.norm(model.normals, axis=1), 1.0, atol=1e-6)
    # Normals point out of the box: +z on the top face's interior.
    top = (model.points[:, 2] > half[2] - 0.002) & np.all(
        np.abs(model.points[:, :2]) < half[:2] - 0.015, axis=1
    )
    assert top.sum() > 100
    assert np.all(model.normals[top] @ [0, 0, 1] > 0.95)
    # The top face is covered (interior extents) and two views see more of the box than one.
    np.testing.assert_allclose(np.ptp(model.points[top], axis=0)[:2], BOX_SIZE[:2] - 0.03, atol=TOL)
    assert len(model) > len(one_view)
    # The head is back where it was.
    assert scene.joint_positions()["head_tilt_joint"] == pytest.approx(DEFAULT_HEAD_TILT, abs=1e-5)


def test_joint_positions_by_name(box_scene):
    scene, _ = box_scene
    before = scene.link_pose("r_gripper_tool_frame")
    saved = scene.joint_positions()
    try:
        scene.set_joint_positions({"r_elbow_flex_joint": saved["r_elbow_flex_joint"] + 0.3})
        assert not np.allclose(scene.link_pose("r_gripper_tool_frame"), before, atol=1e-3)
        with pytest.raises(KeyError, match="no_such_joint"):
            scene.set_joint_positions({"no_such_joint": 0.0})
    finally:
        scene.set_joint_positions(saved)
    np.testing.assert_allclose(scene.link_pose("r_gripper_tool_frame"), before, atol=1e-5)


def test_png_is_written(box_scene, tmp_path):
    scene, frame = box_scene
    path = scene.save_png(tmp_path / "scene.png", frame, title="box on the table")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 20_000


def test_missing_renderer_error_is_clear(monkeypatch):
    def no_device(*args, **kwargs):
        raise RuntimeError("failed to find a rendering device")

    monkeypatch.setattr(sapien.render, "RenderSystem", no_device)
    with pytest.raises(RendererUnavailableError) as info:
        TableScene()
    message = str(info.value)
    assert "scripts/setup_system.sh" in message
    assert "24.3" in message and "lavapipe" in message
    assert "failed to find a rendering device" in message
    assert not render.renderer_available()


def test_xdg_runtime_dir_is_set(monkeypatch):
    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    path = render.ensure_xdg_runtime_dir()
    assert path and os.environ["XDG_RUNTIME_DIR"] == path


def test_too_many_objects():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match="at most 8"):
        TableScene([SceneObject(f"b{i}", box, np.eye(4)) for i in range(9)])


# -- point-cloud helpers on synthetic data (no rendering) ----------------------------------------


def test_estimate_normals_on_a_plane_face_the_viewpoint():
    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(-1, 1, (500, 2)), np.zeros(500)]
    pts = pts @ trimesh.transformations.rotation_matrix(0.4, [1, 0, 0])[:3, :3].T
    plane_normal = trimesh.transformations.rotation_matrix(0.4, [1, 0, 0])[:3, 2]
    normals = estimate_normals(pts, k=12, viewpoint=-3 * plane_normal)
    np.testing.assert_allclose(normals @ plane_normal, -1.0, atol=1e-6)


def test_voxel_downsample_averages_per_voxel():
    pts = np.array([[0.001, 0.001, 0.001], [0.003, 0.003, 0.003], [0.012, 0.0, 0.0]])
    normals = np.array([[0, 0, 1.0], [0, 1.0, 0], [1.0, 0, 0]])
    out, out_n = voxel_downsample(pts, 0.01, normals)
    assert len(out) == 2
    np.testing.assert_allclose(out[0], [0.002, 0.002, 0.002])
    np.testing.assert_allclose(out_n[0], [0, 2**-0.5, 2**-0.5])


def test_fuse_views_maps_into_object_frame():
    rng = np.random.default_rng(1)
    local = np.c_[rng.uniform(-0.05, 0.05, (400, 2)), np.full(400, 0.02)]  # a face at z = 0.02
    views = []
    for yaw in (0.0, 1.0):
        T = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])
        T[:3, 3] = [0.7, 0.1, 0.7]
        views.append(ObjectView(local @ T[:3, :3].T + T[:3, 3], T, np.array([0.0, 0.0, 1.4])))
    model = fuse_object_views(views, voxel=0.01)
    np.testing.assert_allclose(model.points[:, 2], 0.02, atol=1e-9)
    np.testing.assert_allclose(model.normals[:, 2], 1.0, atol=1e-6)


def test_a_frame_without_colour_is_the_same_picture(box_scene):
    """render(color=False) reads every picture but the colour: the same points, depth, masks."""
    scene, frame = box_scene
    bare = scene.render(color=False)
    assert bare.color is None and frame.color is not None
    for name in ("points", "depth", "valid", "segmentation", "T_base_camera", "intrinsics"):
        assert np.array_equal(getattr(bare, name), getattr(frame, name)), name
    with pytest.raises(ValueError, match="without its colour"):
        render.save_scene_png(os.devnull, bare)
    # the points of one object only: the same values there, zeros elsewhere
    box = scene.object_ids["box"]
    only = scene.render(color=False, points_of=[box])
    mask = frame.mask(box)
    assert mask.sum() > 1000
    assert np.array_equal(only.cloud(box), frame.cloud(box))
    assert not only.points[~mask].any() and frame.points[~mask].any()
    assert not scene.render(points_of=()).points.any()


def test_voxel_sums_are_those_of_add_at_bit_for_bit():
    """The per-voxel sums (bincount) equal np.add.at's, the reference, exactly."""
    rng = np.random.default_rng(7)
    pts = rng.normal(0.0, 0.3, (20_000, 3))
    normals = rng.normal(size=(20_000, 3))
    out, out_n = voxel_downsample(pts, 0.02, normals)
    keys = np.floor(pts / 0.02).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    sums, nsum = np.zeros((len(counts), 3)), np.zeros((len(counts), 3))
    np.add.at(sums, inverse, pts)
    np.add.at(nsum, inverse, normals)
    assert np.array_equal(out, sums / counts[:, None])
    assert np.array_equal(out_n, nsum / np.linalg.norm(nsum, axis=1, keepdims=True))
    assert counts.max() > 1  # voxels with several points were summed

"""Tracking rendered objects: known rigid motions recovered, wrong seeds and wrong objects lost.

The clouds are SAPIEN head-Kinect renderings of catalogue objects (CPU lavapipe here) at known
poses, through the project's Kinect noise model (:mod:`skillprior.perception.kinect`: axial and
lateral noise, quantisation, dropout at grazing angles and edges); the object's segment is taken
from the simulator's ids (segmentation is not under test here). The model is the first frame's
single view in the object's frame, so later frames see sides the model lacks.
"""

from __future__ import annotations

import numpy as np
import pytest

from skillprior.geometry import transform_points
from skillprior.perception.kinect import KinectNoise, apply_noise
from skillprior.perception.tracking import (
    TrackerConfig,
    TrackingModel,
    error_summary,
    fit_quality,
    interpolate_poses,
    pose_errors,
    register,
    track_object,
    track_objects,
)
from skillprior.sim.world.objects import make_object
from skillprior.sim.world.scene import SceneObject, TableScene, place_on_table

NAMES = ("box", "mustard_bottle", "bowl")
AWAY = (0.7, -3.0)  # off the table, out of view


def _rot(axis, angle):
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(np.asarray(axis, float) * angle).as_matrix()
    return T


@pytest.fixture(scope="module")
def world():
    models = {n: make_object(n) for n in NAMES}
    objects = [SceneObject(n, m.mesh, place_on_table(m.mesh, *AWAY)) for n, m in models.items()]
    return TableScene(objects), models


def _cloud(scene, name, rng):
    frame = apply_noise(scene.render(), KinectNoise(), rng)
    return frame.points[frame.mask(scene.object_ids[name])]


def _render(world, name, poses, seed=0):
    """Clouds (base_link) of ``name`` at each pose, the other objects away."""
    scene, models = world
    rng = np.random.default_rng(seed)
    for n, m in models.items():
        scene.set_object_pose(n, place_on_table(m.mesh, *AWAY))
    clouds = []
    for T in poses:
        scene.set_object_pose(name, T)
        clouds.append(_cloud(scene, name, rng))
    scene.set_object_pose(name, place_on_table(models[name].mesh, *AWAY))
    return clouds


def _table_motion(mesh, n=6):
    """Slid and turned on the table: 2 cm and 1.5 cm, 7° per frame."""
    return np.array([place_on_table(mesh, 0.64 + 0.02 * k, -0.06 + 0.015 * k, 0.3 + 0.12 * k)
                     for k in range(n)])


def _carried_motion(mesh, n=6):
    """Lifted and carried by a hand: the hand rises 6 cm and moves 10 cm per frame (a
    carrying hand's speed, seen at 1 Hz) while its wrist turns 8° per frame about a tilted axis;
    the object is held 12 cm below the hand."""
    T0 = place_on_table(mesh, 0.62, -0.10, 0.4)
    grasp = np.eye(4)
    grasp[:3, 3] = [0.0, 0.0, -0.12]  # object below the hand
    H0 = T0 @ np.linalg.inv(grasp)
    hands = []
    for k in range(n):
        H = H0 @ _rot([0.3, 0.5, 0.8] / np.linalg.norm([0.3, 0.5, 0.8]), np.radians(8) * k)
        H[:3, 3] += [0.02 * k, 0.10 * k, 0.06 * k]
        hands.append(H)
    hands = np.array(hands)
    return hands @ grasp, hands


def _recovered(mm, deg):
    """The issue's target, on the median of the frames after the first (<= 5 mm, <= 3°), and
    no frame beyond twice it (the track stays on the object)."""
    return (np.median(mm[1:]) <= 5 and np.median(deg[1:]) <= 3
            and mm.max() <= 10 and deg.max() <= 6)


def _model(cloud, pose):
    return TrackingModel(transform_points(np.linalg.inv(pose), cloud))


@pytest.mark.parametrize("name", ["box", "mustard_bottle"])
def test_tracks_a_rendered_object_sliding_on_the_table(world, name):
    poses = _table_motion(world[1][name].mesh)
    clouds = _render(world, name, poses)
    track = track_object(_model(clouds[0], poses[0]), clouds, poses[0])
    mm, deg = pose_errors(track.poses, poses)
    assert not track.lost.any(), track.fitness
    assert _recovered(mm, deg), (mm, deg)
    moved_mm, moved_deg = pose_errors(poses[:1].repeat(len(poses), 0), poses)
    assert moved_mm[-1] > 50 and moved_deg[-1] > 30  # a motion far beyond the errors


def test_tracks_a_carried_object_seeded_by_the_hand(world):
    poses, hands = _carried_motion(world[1]["box"].mesh)
    clouds = _render(world, "box", poses)
    held = np.r_[False, np.ones(len(poses) - 1, bool)]
    track = track_object(_model(clouds[0], poses[0]), clouds, poses[0], hand=hands, attached=held)
    mm, deg = pose_errors(track.poses, poses)
    assert not track.lost.any(), track.fitness
    assert _recovered(mm, deg), (mm, deg)
    # the control: the same frames seeded from the previous pose alone (hand ignored) lose it
    blind = track_object(_model(clouds[0], poses[0]), clouds, poses[0])
    mm_b, _ = pose_errors(blind.poses, poses)
    assert blind.lost.sum() >= 2 or mm_b.max() > 20, (blind.lost, mm_b)


def test_a_seed_far_away_is_reported_lost(world):
    poses = _table_motion(world[1]["box"].mesh, 2)
    clouds = _render(world, "box", poses)
    model = _model(clouds[0], poses[0])
    far = poses[1].copy()
    far[:3, 3] += [0.0, 0.30, 0.0]
    reg = register(model, clouds[1], far)
    assert reg.lost and reg.fitness < 0.1
    np.testing.assert_array_equal(reg.pose, far)  # the seed held, not a made-up pose
    good = register(model, clouds[1], poses[1])  # the same cloud from a near seed is found
    assert not good.lost and good.fitness > 0.9


def test_another_objects_cloud_is_reported_lost(world):
    box_pose = _table_motion(world[1]["box"].mesh, 1)
    box_cloud = _render(world, "box", box_pose)[0]
    model = _model(box_cloud, box_pose[0])
    bowl_pose = place_on_table(world[1]["bowl"].mesh, 0.64, -0.06, 0.3)
    bowl_cloud = _render(world, "bowl", [bowl_pose])[0]
    # seeded where the box was: the bowl stands at the same place
    reg = register(model, bowl_cloud, box_pose[0])
    assert reg.lost, (reg.fitness, reg.rmse)
    assert not register(model, box_cloud, box_pose[0]).lost


def test_too_few_points_is_lost_and_keeps_the_seed():
    model = TrackingModel(np.random.default_rng(0).uniform(-0.05, 0.05, (500, 3)))
    seed = np.eye(4)
    reg = register(model, np.zeros((5, 3)), seed)
    assert reg.lost and reg.n_points == 5
    track = track_object(model, [np.zeros((0, 3))] * 3, seed)
    assert track.seeded[0] and track.lost[1:].all()


def test_fit_quality_counts_inliers():
    grid = np.stack(np.meshgrid(*[np.arange(0, 0.1, 0.005)] * 2, [0.0]), -1).reshape(-1, 3)
    model = TrackingModel(grid)
    inside = grid[::7] + np.array([0, 0, 0.002])
    outside = grid[::7] + np.array([0, 0, 0.05])
    fitness, rmse = fit_quality(model, np.vstack([inside, outside]), np.eye(4))
    assert fitness == pytest.approx(0.5)
    assert rmse == pytest.approx(0.002, abs=2e-4)


def test_pose_errors_closed_form():
    a = np.tile(np.eye(4), (2, 1, 1))
    b = a.copy()
    b[0] = _rot([0, 0, 1], np.radians(10))
    b[0, :3, 3] = [0.003, 0.004, 0.0]
    b[1] = _rot([1, 1, 0] / np.sqrt(2), np.radians(170))
    mm, deg = pose_errors(a, b)
    np.testing.assert_allclose(mm, [5.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(deg, [10.0, 170.0], atol=1e-9)
    s = error_summary([1, 2, 3, 4, 100], [0, 0, 1, 1, 1], lost=[0, 0, 0, 0, 1])
    assert s["tracking_error_mm"] == 3 and s["tracking_error_mm_p95"] == pytest.approx(80.8)
    assert s["lost_fraction"] == pytest.approx(0.2) and s["frames"] == 5
    assert error_summary([], [])["tracking_error_mm"] is None


def test_interpolate_poses():
    P = np.stack([np.eye(4), _rot([0, 0, 1], np.radians(40))])
    P[1, :3, 3] = [0.1, 0, 0]
    out = interpolate_poses([0.0, 1.0], P, [-1.0, 0.5, 2.0])
    _, deg = pose_errors(out, np.stack([P[0], _rot([0, 0, 1], np.radians(20)), P[1]]))
    np.testing.assert_allclose(deg, 0, atol=1e-9)
    np.testing.assert_allclose(out[1, :3, 3], [0.05, 0, 0])
    # an object held rigidly follows the hand between frames exactly
    hand = np.stack([_rot([1, 0, 0], a) for a in np.linspace(0, 1, 5)])
    hand[:, :3, 3] = np.linspace([0, 0, 0], [0.2, 0.1, 0], 5)
    grasp = _rot([0, 1, 0], 0.3)
    grasp[:3, 3] = [0, 0, -0.1]
    held = interpolate_poses([0.0, 1.0], hand[[0, 4]] @ grasp, np.linspace(0, 1, 5),
                             hand_at_frames=hand[[0, 4]], hand=hand)
    np.testing.assert_allclose(held, hand @ grasp, atol=1e-12)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="registration"):
        TrackerConfig(registration="NDT")
    model = TrackingModel(np.random.default_rng(0).uniform(-0.05, 0.05, (500, 3)))
    with pytest.raises(ValueError, match="initial_pose"):
        track_object(model, [np.zeros((0, 3))], np.eye(3))
    with pytest.raises(ValueError, match="hand"):
        track_object(model, [np.zeros((0, 3))] * 2, np.eye(4), attached=[False, True])
    with pytest.raises(ValueError, match=r"cloud must have shape \(P, 3\)"):
        register(model, np.zeros((10, 2)), np.eye(4))


def test_tracks_two_objects_at_once_naming_segments_by_the_seeds(world):
    scene, models = world
    slid = _table_motion(models["box"].mesh, 4)
    carried, hands = _carried_motion(models["mustard_bottle"].mesh, 4)
    carried[:, 1, 3] += 0.2  # to the left of the box, clear of it and of the PR2's right arm
    hands[:, 1, 3] += 0.2
    rng = np.random.default_rng(1)
    segments = []
    for T_box, T_bottle in zip(slid, carried, strict=True):
        scene.set_object_pose("box", T_box)
        scene.set_object_pose("mustard_bottle", T_bottle)
        frame = apply_noise(scene.render(), KinectNoise(), rng)
        segments.append([frame.points[frame.mask(scene.object_ids[n])]
                         for n in ("mustard_bottle", "box")])  # unnamed, in no fixed order
    for n, m in models.items():
        scene.set_object_pose(n, place_on_table(m.mesh, *AWAY))
    seen_seeds = []

    def clouds_at(f, seeds):  # each segment to the object whose seed is nearest its centroid
        seen_seeds.append({n: T.copy() for n, T in seeds.items()})
        out = {}
        for cloud in segments[f]:
            c = cloud.mean(axis=0)
            out[min(seeds, key=lambda n: np.linalg.norm(seeds[n][:3, 3] - c))] = cloud
        return out

    tracks = track_objects(
        {"box": _model(segments[0][1], slid[0]), "bottle": _model(segments[0][0], carried[0])},
        {"box": slid[0], "bottle": carried[0]}, 4, clouds_at, hand=hands,
        attached={"bottle": np.r_[False, True, True, True]})
    assert not tracks["box"].lost.any()  # (a held frame may be lost: it keeps the hand's pose)
    for name, true in (("box", slid), ("bottle", carried)):
        mm, deg = pose_errors(tracks[name].poses, true)
        assert _recovered(mm, deg), (name, mm, deg)
    # the carried bottle's seed came with the hand: within a few mm of where it was
    mm, _ = pose_errors(np.stack([s["bottle"] for s in seen_seeds]), carried)
    assert mm.max() < 5, mm


def test_a_partial_first_view_sliding_off_the_hand_is_caught(world):
    """The PR2's right arm hides most of the bottle in the first frame, so the model is a
    sliver; carried into full view, the sliver slides along the fuller cloud by ~4 cm while
    still explaining 70 % of it. The held-object rule (no correction beyond 2 cm / 10° of the
    hand's prediction) keeps the hand's pose instead."""
    carried, hands = _carried_motion(world[1]["mustard_bottle"].mesh, 4)
    carried[:, 1, 3] -= 0.25
    hands[:, 1, 3] -= 0.25
    clouds = _render(world, "mustard_bottle", carried, seed=1)
    assert len(clouds[0]) < 0.6 * max(len(c) for c in clouds)  # the first view is partial
    held = np.r_[False, True, True, True]
    model = _model(clouds[0], carried[0])
    track = track_object(model, clouds, carried[0], hand=hands, attached=held)
    mm, _ = pose_errors(track.poses, carried)
    assert mm.max() < 10, mm
    loose = TrackingModel(model.points, TrackerConfig(max_correction=(1.0, 180.0)))
    slid = track_object(loose, clouds, carried[0], hand=hands, attached=held)
    mm_slid, _ = pose_errors(slid.poses, carried)
    assert mm_slid.max() > 20 and not slid.lost.any(), mm_slid  # the control: it does slide

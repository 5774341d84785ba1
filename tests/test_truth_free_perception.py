"""Perception without simulator truth: the held object and its grasp from the hand's motion,
the others named by seed points, model frames from the segments (one rendered place demo).

References: the simulator's ids (the segments truly of each object), the true grasp and poses
(scoring only: the perception under test gets none of them)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from skillprior.geometry import transform_points, xyzwxyz_to_poses
from skillprior.perception.grasp import find_held
from skillprior.perception.head_kinect import PerceptionConfig, perceive_demo
from skillprior.perception.kinect import KinectNoise, apply_noise
from skillprior.perception.object_frame import segment_frame
from skillprior.perception.segmentation import name_by_seeds, segment_table_top
from skillprior.perception.tracking import pose_errors


@pytest.fixture(scope="module")
def recorded():
    from skillprior.sim.tasks import get_task
    from skillprior.sim.teach.demonstrator import Demonstrator

    demo, _, frames = Demonstrator(get_task("place"), 0).demonstrate(1)
    return demo, frames


def _perceive(demo, fr, use_truth, scored=True):
    slot, _, T_pic = fr.model_view
    T0 = fr.true_poses[slot][0]
    centre_pic = transform_points(T_pic, transform_points(np.linalg.inv(T0), fr.centres[slot][0]))
    trees = {k: (cKDTree(p), part) for k, (p, part) in fr.part_samples.items()}

    def label_points(k, points):
        return trees[k][1][trees[k][0].query(points)[1]]

    truth = dict(true_poses=fr.true_poses, centres=fr.centres, object_ids=fr.object_ids,
                 robot_ids=fr.robot_ids, label_points=label_points) if scored else {}
    return perceive_demo(
        fr.frames, fr.model_view if scored else (slot, fr.model_view[1], None),
        times=demo.time, hand=fr.hand, held=fr.held,
        rng=np.random.default_rng([int(demo.seed), 1]),
        config=PerceptionConfig(use_truth=use_truth), joints=fr.joints,
        model_view_joints=fr.model_view_joints,
        seeds={s: c[0] for s, c in fr.centres.items() if s != fr.held},
        model_view_seed=centre_pic, **truth)


@pytest.fixture(scope="module")
def both(recorded):
    demo, fr = recorded
    return _perceive(demo, fr, True), _perceive(demo, fr, False)


def test_the_held_object_and_its_grasp(both):
    (_, _), (kinect, seen) = both
    s = kinect.settings
    assert s["held_co_motion"] == 1.0  # its segment followed the hand in every frame
    assert s["grasp_fit"]["upright"] and s["grasp_fit"]["fitness"] > 0.95
    # the cup is round: its grasp is known up to a turn about its axis (ADD-S); the axis itself
    # within a degree
    assert s["grasp_error"]["adds_mm"] < 5 and s["grasp_error"]["axis_deg"] < 1, s
    assert seen["o1"].iou[0] > 0.7


def test_the_segment_moving_with_the_hand_is_the_held_objects(recorded):
    _demo, fr = recorded
    views = [apply_noise(f, KinectNoise.off(), np.random.default_rng(0)) for _, f in fr.frames]
    segs = [segment_table_top(v.points, v.valid, exclude=v.mask(fr.robot_ids),
                              rng=np.random.default_rng(0)) for v in views]
    index = [t for t, _ in fr.frames]
    found = find_held(segs, [v.points for v in views], fr.hand[index])
    assert found.co_motion == 1.0
    for v, seg, c in zip(views, segs, found.clusters, strict=True):
        ids = v.segmentation[seg.labels == c]
        assert np.mean(ids == fr.object_ids["o1"]) > 0.9  # the simulator's ids: the cup's
    # frames of a hand that does not move with it: the segment is not followed
    still = np.repeat(fr.hand[index][:1], len(index), axis=0)
    assert find_held(segs, [v.points for v in views], still).co_motion < 1.0


def test_seeds_name_the_segments_as_the_ids_do(recorded):
    _demo, fr = recorded
    # the rendered picture keeps its depth only: its points from the noise model, switched off
    raw = apply_noise(fr.frames[0][1], KinectNoise.off(), np.random.default_rng(0))
    robot = raw.mask(fr.robot_ids)
    seg = segment_table_top(raw.points, raw.valid, exclude=robot,
                            rng=np.random.default_rng(0))
    clicks = {s: c[0] for s, c in fr.centres.items()}
    named = name_by_seeds(seg, raw.points, clicks, 0.1)
    for slot, cluster in named.items():
        assert cluster >= 0
        ids = raw.segmentation[seg.labels == cluster]
        # the cluster is (mostly) the object's: the reference is the simulator's ids
        assert np.mean(ids == fr.object_ids[slot]) > 0.9, slot
    # a click on the surface (a segment point) names the same cluster as the centre
    surface = {s: seg.cluster_points(raw.points, c)[0] for s, c in named.items()}
    assert name_by_seeds(seg, raw.points, surface, 0.1) == named
    far = name_by_seeds(seg, raw.points, {"o9": np.array([5.0, 5.0, 5.0])}, 0.1)
    assert far == {"o9": -1}


def test_models_and_poses_agree_with_the_truth_using_ones(both, recorded):
    """The model frames differ, the posed models do not: the part boxes (axis-aligned in
    base_link, as the features take them) of the objects on the table agree within 5 mm."""
    _demo, fr = recorded
    (_k_t, seen_t), (k_f, seen_f) = both
    for slot in ("o2", "o3"):
        a = transform_points(xyzwxyz_to_poses(seen_t[slot].pose[:1])[0], seen_t[slot].model_points)
        b = transform_points(xyzwxyz_to_poses(seen_f[slot].pose[:1])[0], seen_f[slot].model_points)
        for fn in (np.min, np.max):
            assert np.abs(fn(a, axis=0) - fn(b, axis=0)).max() < 0.005, slot
        # the truth-free model frame's z is the table's normal, its origin on the table
        T = xyzwxyz_to_poses(seen_f[slot].pose[:1])[0]
        assert T[2, 2] > 0.999 and abs(T[2, 3] - k_f.table_plane[0, 3] * -1) < 0.003
        # tracking: the true pose mapped into the model frame (scoring's offset) is followed
        Tom = np.asarray(k_f.settings["model_frames"][slot]).reshape(4, 4)
        est = xyzwxyz_to_poses(seen_f[slot].frame_pose)
        true = fr.true_poses[slot][k_f.frame_index] @ Tom
        mm, deg = pose_errors(est, true)
        assert np.median(mm) < 5 and np.median(deg) < 5, (slot, mm, deg)
        # ground-truth labels of the model points, through the offset
        assert (seen_f[slot].model_gt_part >= 0).all()


def test_without_any_truth_it_runs_and_scores_nothing(recorded):
    demo, fr = recorded
    kinect, seen = _perceive(demo, fr, False, scored=False)
    assert set(seen) == {"o1", "o2", "o3"}
    for o in seen.values():
        assert (o.iou == 0).all() and (o.visible == 0).all() and (o.model_gt_part == -1).all()
    assert kinect.settings["model_frames"] == {} and "grasp_error" not in kinect.settings
    with pytest.raises(ValueError, match="joints"):
        perceive_demo(fr.frames, fr.model_view, times=demo.time, hand=fr.hand, held="o1",
                      rng=np.random.default_rng(0), config=PerceptionConfig(use_truth=False))


def test_segment_frame_of_a_rotated_box():
    rng = np.random.default_rng(0)
    # a 20 x 6 cm footprint with more points at its +u end (so its long tail is towards -u),
    # turned 30 degrees, on the plane z = 0.65
    u = rng.uniform(-0.1, 0.1, 4000)
    u = np.concatenate([u, rng.uniform(0.05, 0.1, 2000)])
    v = rng.uniform(-0.03, 0.03, len(u))
    a = np.deg2rad(30)
    pts = np.stack([0.7 + np.cos(a) * u - np.sin(a) * v, np.sin(a) * u + np.cos(a) * v,
                    0.65 + rng.uniform(0, 0.05, len(u))], axis=1)
    T = segment_frame(pts, np.array([0, 0, 1.0, -0.65]))
    assert np.allclose(T[:3, 2], [0, 0, 1]) and T[2, 3] == pytest.approx(0.65)
    assert np.allclose(T[:2, 0], [-np.cos(a), -np.sin(a)], atol=0.02)  # x towards the tail
    assert np.allclose(T[:2, 3], pts[:, :2].mean(axis=0))
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3)) and np.linalg.det(T[:3, :3]) > 0
    with pytest.raises(ValueError, match="points"):
        segment_frame(np.zeros((2, 3)), np.array([0, 0, 1.0, 0]))


def test_evaluation_scores_both_in_their_model_frames(both, recorded):
    """perception_metrics on the same demo perceived both ways: the truth-free tracking is
    scored against the true poses mapped into its model frames (without that mapping its
    errors would be the frames' offsets, centimetres), and its grasp errors are reported."""
    import dataclasses

    from skillprior.data import TaskData
    from skillprior.perception.evaluate import perception_metrics

    demo, _ = recorded
    out = {}
    for name, (kinect, seen) in zip(("truth", "truth_free"), both, strict=True):
        objects = {s: dataclasses.replace(o, perceived=seen[s]) for s, o in demo.objects.items()}
        data = TaskData(task="place", skills=list(demo.segments), relevance={}, seed=0,
                        demos=[dataclasses.replace(demo, kinect=kinect, objects=objects)])
        out[name] = perception_metrics(data)
    for name in out:
        assert out[name]["tracking_error_mm"] < 5 and out[name]["segmentation_iou"] > 0.6, name
    assert out["truth"]["grasp"] is None and out["truth"]["held"]["tracking_error_mm"] < 1e-6
    assert out["truth_free"]["grasp"]["adds_mm"]["max"] < 10
    # unmapped, the offsets show: the same figures against the objects' own frames
    kinect, seen = both[1]
    unmapped = dataclasses.replace(kinect, settings={**kinect.settings, "model_frames": {}})
    objects = {s: dataclasses.replace(o, perceived=seen[s]) for s, o in demo.objects.items()}
    data = TaskData(task="place", skills=list(demo.segments), relevance={}, seed=0,
                    demos=[dataclasses.replace(demo, kinect=unmapped, objects=objects)])
    assert perception_metrics(data)["tracking_error_mm"] > 10

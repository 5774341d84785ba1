"""Table-top segmentation from the cloud alone, scored against the simulator's ids.

The rendered cases use a SAPIEN table scene seen by the head Kinect with the noise model on
(lavapipe on a CPU machine); the others are hand-built with known answers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from skillprior.perception.kinect import KinectNoise, apply_noise
from skillprior.perception.segmentation import (
    SegmentationConfig,
    clusters_within,
    fit_plane_ransac,
    name_clusters,
    segment_table_top,
    segmentation_iou,
)

BOX = trimesh.creation.box((0.16, 0.10, 0.08))
CAN = trimesh.creation.cylinder(radius=0.04, height=0.15, sections=48)
CUP = trimesh.creation.cylinder(radius=0.03, height=0.09, sections=32)


@pytest.fixture(scope="module")
def rendered():
    """Noisy head-Kinect frames of three separate objects and of the box touching the can."""
    from skillprior.sim.teach.demonstrator import TUCKED_RIGHT_ARM
    from skillprior.sim.world.scene import SceneObject, TableScene, place_on_table

    objects = [SceneObject("box", BOX, place_on_table(BOX, 0.70, 0.0, 0.3)),
               SceneObject("can", CAN, place_on_table(CAN, 0.65, 0.25), rgba=(0.8, 0.2, 0.2, 1)),
               SceneObject("cup", CUP, place_on_table(CUP, 0.85, -0.22), rgba=(0.2, 0.8, 0.2, 1))]
    scene = TableScene(objects, joints=TUCKED_RIGHT_ARM)
    noise = KinectNoise()
    apart = apply_noise(scene.render(), noise, np.random.default_rng(0))
    centres = {n: scene.object_pose(n)[:3, 3] for n in scene.object_names}
    scene.set_object_pose("box", place_on_table(BOX, 0.70, 0.0))
    scene.set_object_pose("can", place_on_table(CAN, 0.70, 0.05 + 0.04 + 0.0005))  # 0.5 mm gap
    touching = apply_noise(scene.render(), noise, np.random.default_rng(1))
    return {"apart": apart, "touching": touching, "ids": scene.object_ids, "centres": centres,
            "table_z": scene.table.top_z}


def test_separate_objects_are_segmented_with_iou_above_0_9(rendered):
    frame = rendered["apart"]
    seg = segment_table_top(frame.points, frame.valid, rng=np.random.default_rng(0))
    assert seg.n_clusters == 3
    # the table's plane: horizontal, at the table's height
    assert math.degrees(math.acos(seg.plane[2])) < 0.5
    assert -seg.plane[3] == pytest.approx(rendered["table_z"], abs=0.002)
    score = segmentation_iou(seg.labels, frame.segmentation, rendered["ids"], frame.valid)
    assert min(score.iou.values()) >= 0.9, score.iou
    # the clusters named by the objects' positions are the ones the ids match
    named = name_clusters(seg, rendered["centres"], max_distance=0.1)
    assert named == score.cluster


def test_touching_objects_merge_and_the_iou_shows_it(rendered):
    frame = rendered["touching"]
    seg = segment_table_top(frame.points, frame.valid, rng=np.random.default_rng(0))
    assert seg.n_clusters == 2
    score = segmentation_iou(seg.labels, frame.segmentation, rendered["ids"], frame.valid)
    assert score.iou["cup"] >= 0.9
    # the merged cluster is matched to one of the two; the other is left unmatched
    assert min(score.iou["box"], score.iou["can"]) == 0.0
    assert max(score.iou["box"], score.iou["can"]) < 0.75


def _sample_box(rng, lo, hi, n):
    """Points on the top and the four sides of an axis-aligned box (no bottom)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    pts = rng.uniform(lo, hi, (n, 3))
    face = rng.integers(0, 5, n)
    pts[face == 0, 2] = hi[2]
    pts[face == 1, 0] = lo[0]
    pts[face == 2, 0] = hi[0]
    pts[face == 3, 1] = lo[1]
    pts[face == 4, 1] = hi[1]
    return pts


def test_synthetic_cloud_gives_the_known_clusters():
    rng = np.random.default_rng(3)
    table = np.column_stack([rng.uniform(0.45, 1.25, 40_000), rng.uniform(-0.6, 0.6, 40_000),
                             0.65 + rng.normal(0, 0.002, 40_000)])
    a = _sample_box(rng, (0.6, -0.2, 0.65), (0.7, -0.1, 0.75), 6000)
    b = _sample_box(rng, (0.9, 0.1, 0.65), (0.96, 0.2, 0.71), 4000)
    noise = rng.uniform((0.3, -1, 0.3), (1.6, 1, 1.5), (50, 3))  # sparse specks
    points = np.concatenate([table, a, b, noise])
    truth = np.concatenate([np.full(len(table), 1), np.full(len(a), 2), np.full(len(b), 3),
                            np.zeros(len(noise), int)])
    valid = np.ones(len(points), bool)
    seg = segment_table_top(points, valid, rng=np.random.default_rng(0))
    assert seg.n_clusters == 2
    assert seg.plane[:3] @ [0, 0, 1] > math.cos(math.radians(0.5))
    score = segmentation_iou(seg.labels, truth, {"a": 2, "b": 3}, valid)
    # only the bottom 1 cm of the side faces (under min_height) is lost
    assert score.iou["a"] > 0.85 and score.iou["b"] > 0.8
    # excluding b's points removes its cluster
    seg = segment_table_top(points, valid, exclude=truth == 3, rng=np.random.default_rng(0))
    assert seg.n_clusters == 1


def test_an_object_alone_in_two_segments_keeps_both():
    """A handle and a thin shaft 2 cm apart (more than DBSCAN's 1.2 cm) make two clusters; the
    nearest-centre naming keeps one, clusters_within every one near the object, nearest first,
    and not a second object 30 cm away."""
    rng = np.random.default_rng(5)
    table = np.column_stack([rng.uniform(0.45, 1.25, 40_000), rng.uniform(-0.6, 0.6, 40_000),
                             0.65 + rng.normal(0, 0.002, 40_000)])
    handle = _sample_box(rng, (0.60, -0.02, 0.65), (0.70, 0.02, 0.69), 3000)
    shaft = _sample_box(rng, (0.72, -0.005, 0.66), (0.80, 0.005, 0.675), 600)
    other = _sample_box(rng, (0.95, 0.25, 0.65), (1.01, 0.31, 0.71), 2000)
    points = np.concatenate([table, handle, shaft, other])
    seg = segment_table_top(points, np.ones(len(points), bool), rng=np.random.default_rng(0))
    assert seg.n_clusters == 3
    centre = np.concatenate([handle, shaft]).mean(axis=0)
    which = seg.labels[len(table):len(table) + len(handle)][0], \
        seg.labels[len(table) + len(handle):len(table) + len(handle) + len(shaft)][0]
    assert list(name_clusters(seg, {"o1": centre}, 0.1).values()) == [which[0]]
    assert clusters_within(seg, centre, 0.1) == [which[0], which[1]]
    assert clusters_within(seg, centre, 0.01) == []
    with pytest.raises(ValueError, match="max_distance"):
        clusters_within(seg, centre, float("nan"))


def test_ransac_finds_the_plane_among_outliers():
    rng = np.random.default_rng(0)
    n = np.array([0.05, -0.03, 1.0])
    n /= np.linalg.norm(n)
    on = rng.uniform(-0.5, 0.5, (3000, 3))
    on -= np.outer(on @ n - 0.2, n)  # onto n·p = 0.2
    off = rng.uniform(-0.5, 0.5, (3000, 3))
    plane = fit_plane_ransac(np.concatenate([on, off]), 0.005, 200, np.random.default_rng(1),
                             max_tilt_deg=10)
    assert plane[:3] @ n == pytest.approx(1.0, abs=1e-6)
    assert plane[3] == pytest.approx(-0.2, abs=1e-4)
    # a vertical wall is not a table: outside the tilt limit there is no plane to find
    wall = np.column_stack([rng.uniform(-1, 1, 500), np.zeros(500), rng.uniform(0, 1, 500)])
    with pytest.raises(ValueError, match="tilt"):
        fit_plane_ransac(wall, 0.005, 100, np.random.default_rng(1), max_tilt_deg=10)


def test_iou_matching_by_hand():
    truth = np.array([5, 5, 5, 5, 6, 6, 0, 0])
    valid = np.ones(8, bool)
    # clusters numbered the other way round: the matching finds them
    labels = np.array([1, 1, 1, 1, 0, 0, -1, -1])
    score = segmentation_iou(labels, truth, {"a": 5, "b": 6}, valid)
    assert score.iou == {"a": 1.0, "b": 1.0} and score.cluster == {"a": 1, "b": 0}
    # one merged cluster: it goes to a (IoU 4/6), b gets nothing
    labels = np.array([0, 0, 0, 0, 0, 0, -1, -1])
    score = segmentation_iou(labels, truth, {"a": 5, "b": 6}, valid)
    assert score.iou == {"a": pytest.approx(4 / 6), "b": 0.0}
    # pixels without a return do not count
    valid[:2] = False
    score = segmentation_iou(labels, truth, {"a": 5, "b": 6}, valid)
    assert score.iou["a"] == pytest.approx(2 / 4)


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="points must have shape"):
        segment_table_top(np.zeros((4, 3)), np.ones(5, bool))
    with pytest.raises(ValueError, match="only 0 valid points"):
        segment_table_top(np.zeros((4, 3)), np.zeros(4, bool))
    with pytest.raises(ValueError, match="min_height"):
        SegmentationConfig(min_height=0.6)
    with pytest.raises(ValueError, match="labels"):
        segmentation_iou(np.zeros(3), np.zeros(4), {"a": 1}, np.ones(4, bool))

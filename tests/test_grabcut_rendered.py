"""3D GrabCut on a SAPIEN-rendered head-Kinect cloud (not a mesh sample): a few seeds on a box's
top face grow to the face and stop at its edge.

The face is known from the geometry (the box stands on the table: its top is the plane
``table top + height``), not from the code under test. Renders once (CPU lavapipe here).

Finding (seeds 0-9 of the seed point; measured again with seeds 0-19): from the head camera the
top face is 72 % of the box's visible points; with equal weights (the default) a seed of ~30
points grows to the face in 10 of 10 cases (IoU ≥ 0.86; of seeds 10-19 one, 11, stops at IoU
0.44), never crossing to the side; with the ``class_weights=True`` option (the sides' shares of
the points in the unaries) in 2 of 10 (seeds 0 and 5, IoU 0.94; the other 8 stay at the seed,
IoU within 0.04 of the seed's). The default's case is asserted per seed, the option's as that
count.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from skillprior.perception.grabcut import grabcut, grabcut_features
from skillprior.perception.local_features import knn_graph, point_features
from skillprior.point_clouds import estimate_normals, voxel_downsample
from skillprior.sim.world.scene import SceneObject, TableScene, TableSpec, place_on_table

BOX = np.array([0.20, 0.12, 0.08])


@pytest.fixture(scope="module")
def rendered_box():
    box = trimesh.creation.box(BOX)
    scene = TableScene([SceneObject("box", box, place_on_table(box, 0.70, 0.0))])
    frame = scene.render()
    points, _ = voxel_downsample(scene.object_cloud("box", frame), 0.006)
    normals = estimate_normals(points, viewpoint=frame.camera_origin)
    return points, normals


def _iou(a, b):
    return (a & b).sum() / (a | b).sum()


def _segment(rendered_box, seed, **options):
    """GrabCut from the points within 2 cm of a random top point: (labels, seeds, top, side)."""
    p, n = rendered_box
    top_z = TableSpec().top_z + BOX[2]
    top = p[:, 2] > top_z - 0.004  # the face by geometry (a side's points reach 4 mm below it)
    assert 200 < top.sum() < 0.95 * len(p)  # the camera sees the top and a side
    rng = np.random.default_rng(seed)
    centre = p[top][rng.integers(top.sum())]
    seeds = top & (np.linalg.norm(p - centre, axis=1) < 0.02)
    assert 2 <= seeds.sum() <= 40
    res = grabcut(grabcut_features(point_features(p, n)), knn_graph(p), seeds, **options)
    assert np.all(res.labels[seeds]) and not res.degenerate
    return res.labels, seeds, top, p[:, 2] < top_z - 0.02


def _grew_to_the_top(labels, seeds, top, side) -> bool:
    """The face found (IoU > 0.85), far beyond the seeds, and stopped at the edge."""
    iou = _iou(labels, top)
    return bool(iou > 0.85 and iou > _iou(seeds, top) + 0.5
                and (labels & side).sum() < 0.05 * side.sum())


@pytest.mark.parametrize("seed", range(10))
def test_grabcut_grows_seeds_to_the_rendered_top_face(rendered_box, seed):
    labels, seeds, top, side = _segment(rendered_box, seed)  # the default: equal weights
    assert _grew_to_the_top(labels, seeds, top, side), (_iou(labels, top), (labels & side).sum())


def test_grabcut_with_class_weights_grows_only_two_of_ten_seeds_to_the_rendered_top_face(
        rendered_box):
    """The module docstring's finding: with class weights 2 of seeds 0-9 grow to the face,
    the other 8 stay at the seed (IoU with the face at most 0.05 above the seed's)."""
    grew, stayed = [], []
    for seed in range(10):
        labels, seeds, top, side = _segment(rendered_box, seed, class_weights=True)
        if _grew_to_the_top(labels, seeds, top, side):
            grew.append(seed)
        elif _iou(labels, top) < _iou(seeds, top) + 0.05:
            stayed.append(seed)
    assert (len(grew), len(stayed)) == (2, 8), (grew, stayed)

"""The grasp of a mostly hidden tool: free-space consistency against the depth pictures.

A knife-like model (a 2 cm handle and a thin 17 cm blade) is held flat under a downward-looking
camera; an arm over it hides its blade and most of its handle, so the camera sees only the
handle's end. The pictures are rendered with the self filter's z-buffer (an independent
rasteriser of the same boxes); the reference is the true pose the scene was rendered at.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from skillprior.geometry import transform_points
from skillprior.perception.free_space import DepthView, free_space_score, see_through
from skillprior.perception.grasp import estimate_grasp
from skillprior.perception.self_filter import render_depth
from skillprior.perception.tracking import pose_errors

K = np.array([[300.0, 0.0, 80.0], [0.0, 300.0, 60.0], [0.0, 0.0, 1.0]])
H_PX, W_PX = 120, 160


def _camera(x: float = 0.0, y: float = 0.0, height: float = 1.0) -> np.ndarray:
    """Looking straight down from ``height`` above (x, y): OpenCV axes (x right, y down, z
    forward = world −z)."""
    T = np.eye(4)
    T[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    T[:3, 3] = [x, y, height]
    return T


def _box(lo, hi) -> np.ndarray:
    """(12, 3, 3) the triangles of the axis-aligned box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = np.array([[hi[i] if (k >> i) & 1 else lo[i] for i in range(3)] for k in range(8)])
    faces = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return np.array([t for a, b, cc, d in faces
                     for t in ((c[a], c[b], c[cc]), (c[a], c[cc], c[d]))])


def _surface(lo, hi, spacing: float, rng) -> np.ndarray:
    """Points on the box [lo, hi]'s surface, about ``spacing`` apart."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    out = []
    for axis in range(3):
        others = [i for i in range(3) if i != axis]
        area = np.prod(hi[others] - lo[others])
        n = max(int(area / spacing**2), 4)
        for side in (lo[axis], hi[axis]):
            p = rng.uniform(lo, hi, size=(n, 3))
            p[:, axis] = side
            out.append(p)
    return np.concatenate(out)


# the knife in its model frame: origin under its footprint's middle, z up, x along it
HANDLE = ([-0.125, -0.01, 0.0], [-0.045, 0.01, 0.02])
BLADE = ([-0.045, -0.015, 0.0], [0.125, 0.015, 0.004])


@pytest.fixture(scope="module")
def scene():
    return _scene(arm_over_blade=True)


def _scene(arm_over_blade: bool):
    rng = np.random.default_rng(0)
    model = np.concatenate([_surface(*HANDLE, 0.004, rng), _surface(*BLADE, 0.004, rng)])
    # the grasp: the hand (axes as the world's) holds the handle 8 cm from its end, the knife
    # flat, turned 20 degrees about the vertical
    a = np.deg2rad(20.0)
    T_hand_model = np.eye(4)
    T_hand_model[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
    T_hand_model[:3, 3] = -T_hand_model[:3, :3] @ np.array([-0.125 + 0.08, 0.0, 0.01])
    views, hands, clouds = [], [], []
    for k, (hx, hy) in enumerate([(0.0, 0.0), (0.03, -0.02), (-0.02, 0.03)]):
        T_base_hand = np.eye(4)
        T_base_hand[:3, 3] = [hx, hy, 0.3]
        T = T_base_hand @ T_hand_model
        knife = np.concatenate([_box(*HANDLE), _box(*BLADE)])
        knife = transform_points(T, knife.reshape(-1, 3)).reshape(-1, 3, 3)
        # the arm: a slab 10 cm above the knife over all but the handle's last 3.5 cm (or, not
        # over the blade, beside the knife)
        lo, hi = ([-0.09, -0.07, 0.1], [0.25, 0.07, 0.15]) if arm_over_blade \
            else ([-0.05, 0.05, 0.1], [0.25, 0.2, 0.15])
        arm = transform_points(T, _box(lo, hi).reshape(-1, 3))
        arm = arm.reshape(-1, 3, 3)
        table = np.array([[[-2, -2, 0], [2, -2, 0], [2, 2, 0]],
                          [[-2, -2, 0], [2, 2, 0], [-2, 2, 0]]], float)
        cam = _camera(0.05 * k, 0.0)
        depth = render_depth(np.concatenate([knife, arm, table]), cam, K, H_PX, W_PX)
        robot = np.isfinite(render_depth(arm, cam, K, H_PX, W_PX))
        own = render_depth(knife, cam, K, H_PX, W_PX)
        seen = np.isfinite(own) & ~robot & (np.abs(own - depth) < 1e-9)
        # the knife's points the camera saw, in the hand's frame (the fused in-hand cloud)
        v, u = np.nonzero(seen)
        rays = np.stack([(u + 0.5 - K[0, 2]) / K[0, 0], (v + 0.5 - K[1, 2]) / K[1, 1],
                         np.ones(len(u))], axis=1) * depth[v, u][:, None]
        clouds.append(transform_points(np.linalg.inv(T_base_hand), transform_points(cam, rays)))
        views.append(DepthView(depth, np.isfinite(depth), robot, cam, K))
        hands.append(T_base_hand)
    return model, T_hand_model, views, np.stack(hands), clouds


def test_see_through_counts_against_the_measured_depth():
    """A flat picture of the table 1 m away: a point 20 cm in front is seen through, one on it
    seen, one behind it hidden, one on an unknown (robot) pixel neither."""
    depth = np.ones((H_PX, W_PX))
    unknown = np.zeros((H_PX, W_PX), bool)
    unknown[:, :20] = True
    view = DepthView(depth, np.ones_like(unknown), unknown, _camera(), K)
    pts = np.array([[0.0, 0.0, 0.2], [0.01, 0.0, 0.0], [0.0, 0.01, -0.3],
                    [-0.2, 0.0, 0.2]])  # the last one's pixel column is 20 px: unknown
    col = K[0, 0] * pts[3, 0] / 0.8 + K[0, 2]
    assert col < 20
    assert see_through(pts, view) == (1, 1, 3)
    score = free_space_score(pts, [view, view])
    assert (score.through, score.seen, score.total) == (2, 2, 8)
    assert score.consistency == 0.0 and score.see_through == 0.25
    # a point next to an unknown pixel is not free space (the outline may be off by a pixel)
    edge = np.array([[(20.5 - K[0, 2]) / K[0, 0] * 0.8, 0.0, 0.2]])
    assert see_through(edge, view)[0] == 0
    with pytest.raises(ValueError, match="same"):
        DepthView(depth, np.ones((3, 3), bool), unknown, _camera(), K)


def test_a_mostly_hidden_knife_is_not_flipped(scene):
    model, T_true, views, hands, clouds = scene
    n_seen = sum(len(c) for c in clouds)
    assert 30 < n_seen < 0.2 * len(model) * len(views)  # the camera sees only the handle's end
    est = estimate_grasp(model, clouds, np.array([0.0, 0.0, 1.0]), views=views, hands=hands)
    mm, deg = pose_errors(est.T_hand_model[None], T_true[None])
    adds = cKDTree(transform_points(T_true, model)).query(
        transform_points(est.T_hand_model, model))[0].mean()
    # (the hypotheses: turns 10 degrees apart, the cloud at anchors 3 cm apart)
    assert mm[0] < 15 and deg[0] < 10 and adds < 0.006, (mm, deg, adds)
    # the flip end over end about the seen cloud (the same fit to it) is contradicted: the
    # camera saw the table through its blade
    centre = np.concatenate(clouds).mean(axis=0)
    half = np.diag([-1.0, -1.0, 1.0, 1.0])
    flip = np.eye(4)
    flip[:3, 3] = centre
    flip = flip @ half @ np.linalg.inv(flip) @ T_true
    ours = free_space_score([transform_points(h @ est.T_hand_model, model) for h in hands], views)
    flipped = free_space_score([transform_points(h @ flip, model) for h in hands], views)
    assert flipped.through > 10 * max(ours.through, 1) and ours.consistency > flipped.consistency
    assert est.consistency > 0 and est.hypotheses > 0  # (judged on the model's 5 mm voxels)


def test_without_pictures_the_registration_stands(scene):
    model, T_true, views, _hands, clouds = scene
    est = estimate_grasp(model, clouds, np.array([0.0, 0.0, 1.0]))
    assert est.hypotheses == 0 and not est.by_free_space
    # the handle's end alone fits the model slid along itself: what the pictures resolve
    mm, _ = pose_errors(est.T_hand_model[None], T_true[None])
    assert mm[0] > 20, mm
    with pytest.raises(ValueError, match="hands"):
        estimate_grasp(model, clouds, np.array([0.0, 0.0, 1.0]), views=views)


def test_pictures_that_agree_leave_the_registration_alone():
    """The whole knife in view: the registered fit is not contradicted, nothing else judged."""
    model, T_true, views, hands, clouds = _scene(arm_over_blade=False)
    est = estimate_grasp(model, clouds, np.array([0.0, 0.0, 1.0]), views=views, hands=hands)
    assert est.hypotheses == 1 and not est.by_free_space
    assert est.see_through == est.registered_see_through <= 0.02
    mm, deg = pose_errors(est.T_hand_model[None], T_true[None])
    assert mm[0] < 10 and deg[0] < 3, (mm, deg)  # (the registration's own: its height rule)


def test_the_pages_table_is_the_archives():
    """docs/truth_free_perception.md's grasp table is rendered from the committed figures."""
    from pathlib import Path

    from script_modules import load_script

    report = load_script("grasp_report")
    root = Path(__file__).resolve().parents[1]
    ((page, name, render, folder),) = report.DOC_BLOCKS
    text = (root / page).read_text()
    block = render(root / folder)
    assert block.startswith(f"<!-- {name}:begin -->") and block in text
    assert report.replace_block(text, block) == text

"""Tests for skillprior.perception: geometry, 3D GrabCut, part extraction and matching."""

from __future__ import annotations

import dataclasses
import itertools
import warnings

import numpy as np
import pytest
import trimesh
from scipy.integrate import trapezoid

from skillprior.geometry import quat_to_matrix
from skillprior.perception.grabcut import energy, grabcut, grabcut_features, min_cut
from skillprior.perception.interactions import (
    interacting_gt_parts,
    interacting_points,
    subsample_frames,
)
from skillprior.perception.local_features import MIN_POINTS, knn_graph, point_features
from skillprior.perception.part_clusters import cluster_estimates
from skillprior.perception.part_gaussians import (
    bhattacharyya,
    bhattacharyya_matrix,
    fit_part_gaussian,
)
from skillprior.perception.part_iou import part_iou, per_part_iou
from skillprior.perception.part_matching import match_parts, reorder_parts
from skillprior.perception.part_sets import PartConfig, PartSet, PerceptionWarning
from skillprior.perception.parts import extract_parts

# --------------------------------------------------------------------------------------------
# Synthetic scenes

BOX_EXTENTS = (0.2, 0.12, 0.08)
BOX_TOP, BOX_BOTTOM, BOX_XPOS = 0, 1, 2
CUP_BOTTOM, CUP_SIDE, CUP_TOP = 0, 1, 2


def _zquat(a: float) -> np.ndarray:
    return np.array([np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)])


def _box_labels(n: np.ndarray) -> np.ndarray:
    lab = np.full(len(n), -1)
    lab[n[:, 2] > 0.9] = BOX_TOP
    lab[n[:, 2] < -0.9] = BOX_BOTTOM
    lab[n[:, 0] > 0.9] = BOX_XPOS
    lab[n[:, 0] < -0.9] = 3
    lab[n[:, 1] > 0.9] = 4
    lab[n[:, 1] < -0.9] = 5
    return lab


def _cyl_labels(n: np.ndarray) -> np.ndarray:
    lab = np.full(len(n), CUP_SIDE)
    lab[n[:, 2] < -0.9] = CUP_BOTTOM
    lab[n[:, 2] > 0.9] = CUP_TOP
    return lab


def _box_mesh(extents=BOX_EXTENTS) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=extents)
    m.apply_translation((0, 0, extents[2] / 2))  # resting on z = 0
    return m


def _cup_mesh() -> trimesh.Trimesh:
    m = trimesh.creation.cylinder(radius=0.03, height=0.07, sections=48)
    m.apply_translation((0, 0, 0.035))
    return m


def _cloud(mesh: trimesh.Trimesh, n: int, seed: int, labeler) -> dict:
    p, face = trimesh.sample.sample_surface(mesh, n, seed=seed)
    nrm = mesh.face_normals[face]
    return {"points": np.asarray(p), "normals": np.asarray(nrm), "gt_part": labeler(nrm)}


def place_demo(seed: int = 0, n_box: int = 1500, n_cup: int = 800, duration: float = 5.0,
               hz: float = 10.0, distractor: bool = True) -> tuple[dict, np.ndarray]:
    """A cup-like cylinder lowered onto a (rotated) box's top over 3 s, then resting there.

    The box sits on a table at z = 0.7 in base_link; a distractor box stands 0.35 m away.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration + 1e-9, 1.0 / hz)
    a = 0.5 + 0.1 * rng.standard_normal()
    box_pos = np.array([0.6, 0.05, 0.70])
    rot = quat_to_matrix(_zquat(a))
    offset = rot @ np.array([0.03 + 0.01 * rng.standard_normal(), -0.01, 0.0])
    height = np.clip(0.12 * (1 - t / 3.0), 0.0, None)
    jitter = 0.001 * rng.standard_normal((t.size, 3)) * (height[:, None] == 0)  # tracking noise
    cup_pos = box_pos + offset + np.stack([0 * t, 0 * t, BOX_EXTENTS[2] + height], 1) + jitter
    poses = {
        "box": np.tile(np.r_[box_pos, _zquat(a)], (t.size, 1)),
        "cup": np.concatenate([cup_pos, np.tile(_zquat(1.0), (t.size, 1))], 1),
        "far": np.tile(np.r_[0.6, -0.35, 0.70, _zquat(0.0)], (t.size, 1)),
    }
    clouds = {
        "box": _cloud(_box_mesh(), n_box, seed + 1, _box_labels),
        "cup": _cloud(_cup_mesh(), n_cup, seed + 2, _cyl_labels),
        "far": _cloud(_box_mesh((0.06, 0.06, 0.1)), 400, seed + 3, _box_labels),
    }
    names = ["box", "cup", "far"] if distractor else ["box", "cup"]
    return {n: {**clouds[n], "pose": poses[n], "time": t} for n in names}, t


def _extract(objs, t=None, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PerceptionWarning)
        return extract_parts(objs, t, **kw)


# --------------------------------------------------------------------------------------------
# Geometry


def test_plane_features():
    # A regular grid: interior neighbourhoods of whole distance shells (1+4+4+4+8 = 21 points)
    # are isotropic in the plane, so e1 = e2, e3 = 0: planarity 1, curvature 0.
    g = np.arange(-15, 16) * 0.01
    uv = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    p = np.c_[uv, np.zeros(len(uv))] @ quat_to_matrix(_zquat(0.3)).T + [0.1, 0.2, 0.3]
    n = np.tile([0.0, 0.0, 1.0], (len(p), 1))
    pf = point_features(p, n, k=21)
    inner = np.all(np.abs(uv) < 0.125, axis=1)
    assert np.max(pf.curvature) < 1e-9
    assert np.allclose(pf.planarity[inner], 1.0, atol=1e-6)
    assert np.allclose(pf.linearity[inner], 0.0, atol=1e-6)
    assert np.allclose(pf.normals, [0, 0, 1], atol=1e-6)  # oriented with the given normals
    pf_down = point_features(p, -n, k=21)
    assert np.allclose(pf_down.normals, [0, 0, -1], atol=1e-6)
    assert np.allclose(pf.linearity + pf.planarity + pf.scattering, 1.0)
    assert np.allclose(pf.eigenvalues.sum(1), 1.0)
    X = pf.matrix(("position", "normal", "curvature", "planarity"))
    assert X.shape == (len(p), 8)
    # Random samples of a plane: still curvature 0 and planar-dominated (planarity > linearity).
    rng = np.random.default_rng(0)
    q = np.c_[rng.uniform(-0.15, 0.15, (2000, 2)), np.zeros(2000)]
    pq = point_features(q, None, k=16)
    assert np.max(pq.curvature) < 1e-9 and np.max(pq.scattering) < 1e-9
    assert np.mean(pq.planarity > pq.linearity) > 0.8


def test_sphere_normals_radial():
    rng = np.random.default_rng(1)
    d = rng.standard_normal((3000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = 0.1 * d + [0.3, -0.2, 0.5]
    pf = point_features(p, None, k=16)  # no normals: oriented away from the centroid
    assert np.min(np.einsum("ij,ij->i", pf.normals, d)) > 0.98
    assert np.allclose(np.linalg.norm(pf.normals, axis=1), 1.0)
    assert 0.0 < np.median(pf.curvature) < 0.05  # curved, but gently at this neighbourhood size
    assert np.mean(pf.planarity > pf.linearity) > 0.8


def test_line_linearity():
    rng = np.random.default_rng(2)
    s = rng.uniform(0, 0.5, 500)
    p = np.outer(s, [1.0, 2.0, -0.5]) / np.sqrt(5.25) + 1e-5 * rng.standard_normal((500, 3))
    pf = point_features(p, None, k=10)
    assert np.median(pf.linearity) > 0.99
    assert np.median(pf.planarity) < 0.01


def test_knn_graph_symmetric():
    rng = np.random.default_rng(3)
    p = rng.random((200, 3))
    e = knn_graph(p, k=5)
    assert e.dtype == np.int64 and e.shape[1] == 2
    assert np.all(e[:, 0] < e[:, 1])
    assert len({tuple(x) for x in e}) == len(e)
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    np.fill_diagonal(d, np.inf)
    nearest = np.argsort(d, axis=1)[:, :5]
    edges = {tuple(x) for x in e}
    for i in range(200):
        for j in nearest[i]:
            assert (min(i, j), max(i, j)) in edges
    # Each edge is a kNN relation one way or the other.
    for i, j in e[:50]:
        assert j in nearest[i] or i in nearest[j]


@pytest.mark.parametrize("n", [0, MIN_POINTS - 1])
def test_geometry_tiny_cloud(n):
    with pytest.raises(ValueError, match="at least"):
        point_features(np.zeros((n, 3)))
    with pytest.raises(ValueError, match="at least"):
        knn_graph(np.zeros((n, 3)))


def test_geometry_nan_cloud():
    p = np.random.default_rng(0).random((50, 3))
    p[7, 1] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        point_features(p)


# --------------------------------------------------------------------------------------------
# GrabCut


@pytest.mark.parametrize("seed", range(6))
def test_min_cut_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = 8
    unary = rng.normal(0.0, 2.0, (n, 2))
    edges = np.array([(i, j) for i, j in itertools.combinations(range(n), 2)
                      if rng.random() < 0.4] or [(0, 1)])
    weight = rng.uniform(0.0, 2.0, len(edges))
    lab = min_cut(unary, edges, weight)
    best = min(energy(np.array(bits, bool), unary, edges, weight)
               for bits in itertools.product([0, 1], repeat=n))
    assert energy(lab, unary, edges, weight) == pytest.approx(best, abs=1e-9)


def test_min_cut_potts_smooths():
    # A chain whose middle node weakly prefers label 0 is pulled to 1 by its neighbours.
    unary = np.array([[5.0, 0.0], [0.0, 0.5], [5.0, 0.0]])
    edges = np.array([[0, 1], [1, 2]])
    assert min_cut(unary, edges, 1.0).tolist() == [True, True, True]
    assert min_cut(unary, edges, 0.1).tolist() == [True, False, True]


def _box_cloud(seed=0, n=1500):
    c = _cloud(_box_mesh(), n, seed, _box_labels)
    return c["points"], c["normals"], c["gt_part"]


def _iou(a, b):
    return (a & b).sum() / (a | b).sum()


@pytest.mark.parametrize("seed", range(3))
def test_grabcut_box_top_from_few_seeds(seed):
    p, n, gt = _box_cloud(seed)
    top = gt == BOX_TOP
    pf = point_features(p, n)
    X = grabcut_features(pf)
    edges = knn_graph(p)
    rng = np.random.default_rng(seed)
    centre = p[top][rng.integers(top.sum())]
    seed_mask = top & (np.linalg.norm(p - centre, axis=1) < 0.015)
    assert 2 <= seed_mask.sum() <= 20
    res = grabcut(X, edges, seed_mask)
    assert res.converged and not res.degenerate
    assert np.all(res.labels[seed_mask])
    assert _iou(res.labels, top) > 0.9
    assert _iou(res.labels, top) > _iou(seed_mask, top) + 0.5  # beats the seed by far
    assert not np.any(res.labels & (gt == BOX_BOTTOM))


def test_grabcut_bad_input():
    p, n, _ = _box_cloud(0, 200)
    X = grabcut_features(point_features(p, n))
    e = knn_graph(p)
    with pytest.raises(ValueError, match="no point"):
        grabcut(X, e, np.zeros(200, bool))
    with pytest.raises(ValueError, match="shape"):
        grabcut(X, e, np.ones(10, bool))
    Xn = X.copy()
    Xn[3, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        grabcut(Xn, e, np.eye(1, 200, 0, dtype=bool)[0])
    # A seed covering everything: flagged as degenerate, not an exception.
    res = grabcut(X, e, np.ones(200, bool))
    assert res.degenerate and res.labels.all()


# --------------------------------------------------------------------------------------------
# Bhattacharyya kernel


def _gauss_pdf(x, m, c):
    d = x - m
    ci = np.linalg.inv(c)
    q = np.einsum("...i,ij,...j->...", d, ci, d)
    return np.exp(-0.5 * q) / np.sqrt((2 * np.pi) ** len(m) * np.linalg.det(c))


def test_bhattacharyya_closed_form_1d():
    m1, s1, m2, s2 = 0.1, 0.3, 0.7, 0.5
    x = np.linspace(-5, 6, 200001)
    p = _gauss_pdf(x[:, None], np.array([m1]), np.array([[s1**2]]))
    q = _gauss_pdf(x[:, None], np.array([m2]), np.array([[s2**2]]))
    numeric = trapezoid(np.sqrt(p * q), x)
    closed = np.sqrt(2 * s1 * s2 / (s1**2 + s2**2)) * np.exp(-((m1 - m2) ** 2)
                                                             / (4 * (s1**2 + s2**2)))
    assert bhattacharyya(m1, s1**2, m2, s2**2) == pytest.approx(closed, rel=1e-10)
    assert closed == pytest.approx(numeric, rel=1e-6)


def test_bhattacharyya_closed_form_2d_and_identity():
    m1, m2 = np.array([0.0, 0.2]), np.array([0.3, -0.1])
    c1 = np.array([[0.09, 0.03], [0.03, 0.05]])
    c2 = np.array([[0.04, -0.01], [-0.01, 0.16]])
    g = np.linspace(-2.5, 2.5, 1001)
    xx = np.stack(np.meshgrid(g, g, indexing="ij"), -1)
    integrand = np.sqrt(_gauss_pdf(xx, m1, c1) * _gauss_pdf(xx, m2, c2))
    numeric = trapezoid(trapezoid(integrand, g, axis=1), g)
    k = bhattacharyya(m1, c1, m2, c2)
    assert k == pytest.approx(numeric, rel=1e-5)
    assert 0.0 < k < 1.0
    assert bhattacharyya(m2, c2, m1, c1) == pytest.approx(k, rel=1e-12)
    assert bhattacharyya(m1, c1, m1, c1) == pytest.approx(1.0, abs=1e-12)
    km = bhattacharyya_matrix(np.stack([m1, m2]), np.stack([c1, c2]), np.stack([m1, m2]),
                              np.stack([c1, c2]))
    assert np.allclose(np.diag(km), 1.0) and np.allclose(km, km.T)


def test_part_gaussian_adds_hyperparameters():
    p = np.array([[0.1, 0.2, 0.3]])
    n = np.array([[0.0, 0.0, 1.0]])
    mean, cov = fit_part_gaussian(p, n)
    assert np.allclose(mean, [0.1, 0.2, 0.3, 0, 0, 1])
    assert np.allclose(cov, np.diag([0.025**2] * 3 + [0.25**2] * 3))
    with pytest.raises(ValueError, match="empty"):
        fit_part_gaussian(p, n, np.zeros(1, bool))


# --------------------------------------------------------------------------------------------
# Frames, poses, interactions


def test_quat_and_frames():
    assert np.allclose(quat_to_matrix([1, 0, 0, 0]), np.eye(3))
    r = quat_to_matrix(_zquat(np.pi / 2))
    assert np.allclose(r @ [1, 0, 0], [0, 1, 0])
    with pytest.raises(ValueError):
        quat_to_matrix([0, 0, 0, 0])
    t = np.arange(0, 4.95, 0.1)  # 0 .. 4.9 s at 10 Hz
    assert subsample_frames(t).tolist() == [0, 10, 20, 30, 40, 49]
    assert subsample_frames(t, include_last=False).tolist() == [0, 10, 20, 30, 40]
    assert subsample_frames(np.array([0.0, 0.4, 1.3, 2.0])).tolist() == [0, 2, 3]


def test_interacting_points_rule():
    rng = np.random.default_rng(0)
    grid = np.c_[rng.uniform(0, 0.1, (300, 2)), np.zeros(300)]
    up, down = np.tile([0, 0, 1.0], (300, 1)), np.tile([0, 0, -1.0], (300, 1))
    above = grid + np.array([0, 0, 0.015])
    assert interacting_points(grid, up, above, down).all()
    assert not interacting_points(grid, up, above, up).any()  # normals not opposed
    assert not interacting_points(grid, up, grid + np.array([0, 0, 0.03]), down).any()  # too far
    tilted = np.tile([0, np.sin(1.1), -np.cos(1.1)], (300, 1))  # dot = -cos(1.1) = -0.45
    assert not interacting_points(grid, up, above, tilted).any()


# --------------------------------------------------------------------------------------------
# Part extraction on synthetic demos


def test_place_demo_parts_match_ground_truth():
    objs, t = place_demo(seed=0)
    with pytest.warns(PerceptionWarning, match="far: never interacts"):
        parts = extract_parts(objs, t)
    box, cup, far = parts["box"], parts["cup"], parts["far"]
    assert box.n_parts == 1 and cup.n_parts == 1
    assert box.interacts_with == ("cup",) and cup.interacts_with == ("box",)
    assert interacting_gt_parts(objs["box"]["gt_part"], box.interacting).tolist() == [BOX_TOP]
    assert part_iou(box.labels, objs["box"]["gt_part"], box.interacting) > 0.7
    assert _iou(box.labels == 0, objs["box"]["gt_part"] == BOX_TOP) > 0.7
    assert _iou(cup.labels == 0, objs["cup"]["gt_part"] == CUP_BOTTOM) > 0.7
    # The part is more than the contact: GrabCut grew the seed over the face.
    assert box.masks[0].sum() > 1.5 * box.interacting.sum()
    # Part Gaussians in the object frame: the top sits at z = 0.08 with normal +z.
    assert box.means[0][2] == pytest.approx(BOX_EXTENTS[2], abs=2e-3)
    assert box.means[0][5] == pytest.approx(1.0, abs=1e-3)
    # The rest and the non-interacting object.
    assert np.array_equal(box.rest_mask, box.labels < 0)
    assert box.labels_with_rest.max() == 1 and box.labels_with_rest.min() == 0
    assert not far.interacted and far.n_parts == 0 and far.rest_mask.all()
    assert any("never interacts" in s for s in far.notes)
    assert np.all(far.labels == -1)
    assert all(e.converged for e in box.estimates)
    assert len(box.estimates) >= 2 and box.support.sum() == len(box.estimates)


def test_two_contacts_give_two_parts():
    """The cup rests on the box's top, then is held against its +x side: two parts."""
    t = np.arange(0, 8.01, 0.1)
    cpos = np.zeros((t.size, 3))
    for i, ti in enumerate(t):
        if ti <= 2:
            cpos[i] = [0.6, 0, 0.78 + 0.1 * (1 - ti / 2)]
        elif ti <= 3:
            cpos[i] = [0.6, 0, 0.78]
        elif ti <= 5:
            s = (ti - 3) / 2
            cpos[i] = [0.6 + 0.13 * s, 0, 0.78 + 0.05 * np.sin(np.pi * s) - 0.06 * s]
        else:
            cpos[i] = [0.73, 0, 0.72]
    objs = {
        "box": {**_cloud(_box_mesh(), 1500, 3, _box_labels), "time": t,
                "pose": np.tile(np.r_[0.6, 0, 0.7, 1, 0, 0, 0], (t.size, 1))},
        "cup": {**_cloud(_cup_mesh(), 800, 4, _cyl_labels), "time": t,
                "pose": np.c_[cpos, np.tile([1.0, 0, 0, 0], (t.size, 1))]},
    }
    parts = _extract(objs)
    box = parts["box"]
    assert box.n_parts == 2
    ious = per_part_iou(box.masks, objs["box"]["gt_part"], box.interacting)
    assert set(ious) == {BOX_TOP, BOX_XPOS}
    assert min(ious.values()) > 0.7
    assert max(box.n_clusters_scores, key=box.n_clusters_scores.get) == 2
    assert not np.any(box.masks[0] & box.masks[1])


def test_cluster_majority_vote():
    rng = np.random.default_rng(0)
    p, n, gt = _box_cloud(0, 600)
    top, side = gt == BOX_TOP, gt == BOX_XPOS
    masks = []
    for _ in range(4):  # noisy copies of the top
        m = top.copy()
        m[rng.choice(np.nonzero(top)[0], 5, replace=False)] = False
        masks.append(m)
    extra = np.nonzero(side)[0][:3]
    masks[0][extra] = True  # in 1 of 4 estimates: not in the part
    masks.append(side.copy())
    masks.append(side.copy())
    parts, support, assign, scores = cluster_estimates(np.stack(masks), p, n)
    assert parts.shape[0] == 2 and support.tolist() == [4, 2]
    assert assign.tolist() == [0, 0, 0, 0, 1, 1]
    assert np.array_equal(parts[1], side)
    assert not parts[0][extra].any()
    assert _iou(parts[0], top) > 0.97
    assert scores[2] == max(scores.values())


def _kernel_of(masks, p, n):
    """The Bhattacharyya kernel between the estimates' Gaussians, from the public pieces."""
    g = [fit_part_gaussian(p, n, m) for m in masks]
    mu, cov = np.stack([x[0] for x in g]), np.stack([x[1] for x in g])
    k = bhattacharyya_matrix(mu, cov, mu, cov)
    k = 0.5 * (k + k.T)
    np.fill_diagonal(k, 1.0)
    return k


def _block_score(kernel, assign):
    """Mean intra- minus mean inter-cluster kernel value, one pair (i, j) at a time; the
    intra values are every (i, j) in one cluster, i == j included (the diagonal blocks)."""
    intra, inter = [], []
    for i in range(len(assign)):
        for j in range(len(assign)):
            (intra if assign[i] == assign[j] else inter).append(kernel[i, j])
    return np.mean(intra) - (np.mean(inter) if inter else 0.0)


def test_cluster_scores_every_count_by_one_rule():
    """Two copies of the top and the +x side: the scores of 1, 2 and 3 clusters are the
    block rule's (the diagonal counted for every count, not only for all singletons), and
    two clusters win."""
    p, n, gt = _box_cloud(0, 600)
    top, side = gt == BOX_TOP, gt == BOX_XPOS
    top2 = top.copy()
    top2[np.nonzero(top)[0][:4]] = False
    masks = np.stack([top, top2, side])
    kernel = _kernel_of(masks, p, n)
    assert kernel[0, 1] > 0.9 and kernel[0, 2] < 0.2  # the case is what it claims
    parts, _, assign, scores = cluster_estimates(masks, p, n)
    assert scores[1] == pytest.approx(_block_score(kernel, [0, 0, 0]), abs=1e-12)
    assert scores[2] == pytest.approx(_block_score(kernel, [0, 0, 1]), abs=1e-12)
    assert scores[3] == pytest.approx(_block_score(kernel, [0, 1, 2]), abs=1e-12)
    # one cluster's intra mean holds its 3 unit diagonal entries: (3 + sum off) / 9
    off = kernel[~np.eye(3, dtype=bool)]
    assert scores[1] == pytest.approx((3 + off.sum()) / 9, abs=1e-12)
    assert max(scores, key=scores.get) == 2 and assign.tolist() == [0, 0, 1]
    assert np.array_equal(parts[0], top2) and np.array_equal(parts[1], side)


@pytest.mark.parametrize("same", [True, False])
def test_two_estimates_split_only_when_apart(same):
    """Two estimates: the same region twice is one part; the top and the side are two parts
    (merged, their majority part, the intersection, would be empty)."""
    p, n, gt = _box_cloud(1, 600)
    top, side = gt == BOX_TOP, gt == BOX_XPOS
    masks = np.stack([top, top if same else side])
    parts, support, _, _ = cluster_estimates(masks, p, n)
    if same:
        assert parts.shape[0] == 1 and support.tolist() == [2]
        assert np.array_equal(parts[0], top)
    else:
        assert parts.shape[0] == 2 and support.tolist() == [1, 1]
        assert {tuple(np.nonzero(x)[0]) for x in parts} == {tuple(np.nonzero(top)[0]),
                                                             tuple(np.nonzero(side)[0])}


def test_one_estimate_and_identical_estimates_are_one_part():
    """Edge cases of the number-of-clusters score: one estimate is one cluster scored 1 (its
    own unit kernel value, nothing to subtract); three copies of one region (kernel 1 between
    all) score 1 as one cluster and 0 for every split (intra 1 minus inter 1), so stay one."""
    p, n, gt = _box_cloud(3, 600)
    top = gt == BOX_TOP
    parts, support, assign, scores = cluster_estimates(top[None], p, n)
    assert scores == {1: 1.0} and support.tolist() == [1] and assign.tolist() == [0]
    assert parts.shape[0] == 1 and np.array_equal(parts[0], top)
    parts, support, assign, scores = cluster_estimates(np.stack([top] * 3), p, n)
    assert sorted(scores) == [1, 2, 3]
    assert scores[1] == pytest.approx(1.0, abs=1e-9)
    assert scores[2] == pytest.approx(0.0, abs=1e-9) and scores[3] == pytest.approx(0.0, abs=1e-9)
    assert support.tolist() == [3] and assign.tolist() == [0, 0, 0]
    assert np.array_equal(parts[0], top)


def test_majority_vote_over_known_masks():
    """Three estimates of the top: a point in 2 of 3 is in the part, one in 1 of 3 is not;
    of two estimates the part is their intersection (more than half of 2 is 2)."""
    p, n, gt = _box_cloud(2, 600)
    idx = np.nonzero(gt == BOX_TOP)[0]
    a, b, c = idx[:5], idx[5:10], idx[10:15]  # a in none, b in 2 of 3, c in 1 of 3
    masks = np.stack([gt == BOX_TOP] * 3)
    masks[:, a] = False
    masks[0, b] = False
    masks[1:, c] = False
    parts, support, _, _ = cluster_estimates(masks, p, n)
    want = gt == BOX_TOP
    want[a] = want[c] = False
    assert parts.shape[0] == 1 and support.tolist() == [3]
    assert np.array_equal(parts[0], want)
    parts2, _, _, _ = cluster_estimates(masks[:2], p, n)
    assert parts2.shape[0] == 1 and np.array_equal(parts2[0], masks[0] & masks[1])


# --------------------------------------------------------------------------------------------
# Matching


def _permute(ps: PartSet, order) -> PartSet:
    """ps with parts ``order`` (a permutation or subset), renumbered as if extracted so."""
    out = reorder_parts(ps, list(order))
    return dataclasses.replace(out, source=np.arange(out.n_parts))


def _oracle_demos(n_demo=4, seed=0):
    demos = []
    for d in range(n_demo):
        objs, t = place_demo(seed=seed + d, n_box=600, n_cup=300, distractor=False)
        demos.append((objs, _extract(objs, t, mode="oracle")))
    return demos


def test_match_permutes_shuffled_parts_back():
    demos = _oracle_demos(4)
    rng = np.random.default_rng(0)
    shuffled, perms = [], []
    for i, (_, ps) in enumerate(demos):
        perm = np.arange(6) if i == 0 else rng.permutation(6)
        perms.append(perm)
        shuffled.append({"box": _permute(ps["box"], perm), "cup": ps["cup"]})
    matched, report = match_parts(shuffled)
    assert report.frac_mode == 1.0 and report.frac_more == 0.0 and report.frac_fewer == 0.0
    assert report.mode == {"box": 6, "cup": 3} and report.prototype["box"] == 0
    assert not report.dropped and not report.filled
    for d, m in enumerate(matched):
        # Part i of every demo is the prototype's part i: the same gt part.
        assert m["box"].gt_ids.tolist() == list(range(6))
        assert np.array_equal(perms[d][m["box"].source], np.arange(6))
        assert m["cup"].gt_ids.tolist() == [0, 1, 2]


def test_match_drops_extra_and_fills_missing():
    demos = [ps for _, ps in _oracle_demos(5, seed=10)]
    # demo 1: the box top missing (4 of 5 demos still have 6 parts, so the mode stays 6).
    keep = [1, 2, 3, 4, 5]
    demos[1] = {**demos[1], "box": _permute(demos[1]["box"], keep)}
    # demo 2: the cup's bottom doubled (an extra, redundant estimate).
    cup = demos[2]["cup"]
    demos[2] = {**demos[2], "cup": _permute(cup, [0, 1, 2, 0])}
    matched, report = match_parts(demos)
    assert report.mode == {"box": 6, "cup": 3}
    assert report.counts[1].tolist() == [5, 3] and report.counts[2].tolist() == [6, 4]
    assert report.frac_mode == pytest.approx(8 / 10)
    assert report.frac_fewer == pytest.approx(1 / 10)
    assert report.frac_more == pytest.approx(1 / 10)
    assert len(report.dropped) == 1 and report.dropped[0][:2] == (2, "cup")
    assert len(report.filled) == 1 and report.filled[0][:3] == (1, "box", BOX_TOP)
    box1 = matched[1]["box"]
    assert box1.n_parts == 6 and box1.filled.tolist() == [True] + [False] * 5
    assert box1.gt_ids[1:].tolist() == [1, 2, 3, 4, 5]
    # The top was replaced by the rest (the points of no part: the top's own points here).
    assert box1.source[0] == -1 and np.array_equal(box1.masks[0], demos[1]["box"].rest_mask)
    assert matched[2]["cup"].n_parts == 3 and matched[2]["cup"].gt_ids.tolist() == [0, 1, 2]
    assert "fewer" in report.summary()


def test_match_by_order_and_bad_demos():
    a = _oracle_demos(2, seed=20)
    d0, d1 = a[0][1], a[1][1]
    renamed = {"block": d1["box"], "mug": d1["cup"]}
    with pytest.raises(ValueError, match="by='order'"):
        match_parts([d0, renamed])
    matched, report = match_parts([d0, renamed], by="order")
    assert list(matched[1]) == ["block", "mug"] and report.frac_mode == 1.0
    with pytest.raises(ValueError, match="different numbers of objects"):
        match_parts([d0, {"box": d1["box"]}])
    with pytest.raises(ValueError):
        match_parts([])


def test_match_reports_objects_without_parts():
    demos = []
    for s in range(3):
        objs, t = place_demo(seed=30 + s, n_box=500, n_cup=300)
        demos.append(_extract(objs, t))
    matched, report = match_parts(demos)
    assert report.mode == {"box": 1, "cup": 1, "far": 0}
    assert sorted(report.without_parts) == [(0, "far"), (1, "far"), (2, "far")]
    assert all(m["far"].n_parts == 0 for m in matched)
    assert all(m["box"].n_parts == 1 for m in matched)


# --------------------------------------------------------------------------------------------
# Oracle, IoU, bad input


def test_oracle_modes():
    objs, t = place_demo(seed=1, n_box=500, n_cup=300)
    all_parts = _extract(objs, t, mode="oracle")
    assert all_parts["box"].n_parts == 6 and all_parts["box"].gt_ids.tolist() == list(range(6))
    inter = _extract(objs, t, mode="oracle_interacting")
    assert inter["box"].gt_ids.tolist() == [BOX_TOP]
    assert inter["cup"].gt_ids.tolist() == [CUP_BOTTOM]
    assert inter["far"].n_parts == 0
    gt = objs["box"]["gt_part"]
    assert part_iou(inter["box"].labels, gt, inter["box"].interacting) == 1.0
    no_gt = {k: {f: v for f, v in o.items() if f != "gt_part"} for k, o in objs.items()}
    with pytest.raises(ValueError, match="gt_part"):
        _extract(no_gt, t, mode="oracle")


def test_part_iou_by_hand():
    gt = np.array([0, 0, 0, 0, 1, 1, 2, 2])
    labels = np.array([0, 0, 0, -1, 1, -1, -1, -1])
    assert per_part_iou(labels, gt) == {0: 0.75, 1: 0.5, 2: 0.0}
    assert part_iou(labels, gt, [0, 1]) == pytest.approx(0.625)
    inter = np.array([1, 1, 1, 1, 1, 0, 0, 0], bool)  # gt 1 holds 1/5 >= min_share
    assert interacting_gt_parts(gt, inter).tolist() == [0, 1]
    assert interacting_gt_parts(gt, inter, min_share=0.3).tolist() == [0]
    assert np.isnan(part_iou(labels, gt, np.zeros(8, bool)))
    assert part_iou(np.full(8, -1), gt, [0]) == 0.0


@pytest.mark.parametrize("n", [0, 3])
def test_extract_empty_or_tiny_cloud(n):
    objs, t = place_demo(seed=0, n_box=300, n_cup=200)
    objs["cup"] = {**objs["cup"], "points": objs["cup"]["points"][:n],
                   "normals": objs["cup"]["normals"][:n], "gt_part": objs["cup"]["gt_part"][:n]}
    with pytest.raises(ValueError, match="cup"):
        _extract(objs, t)


def test_extract_nan_cloud_raises_or_is_flagged():
    objs, t = place_demo(seed=0, n_box=800, n_cup=400, distractor=False)
    pts = objs["box"]["points"].copy()
    bad = np.nonzero(objs["box"]["gt_part"] == BOX_TOP)[0][:5]
    pts[bad, 0] = np.nan
    objs["box"] = {**objs["box"], "points": pts}
    with pytest.raises(ValueError, match="box: 5 of 800 rows"):
        _extract(objs, t)
    with pytest.warns(PerceptionWarning, match="box: 5 of 800 rows"):
        parts = extract_parts(objs, t, config=PartConfig(nan_policy="drop"))
    box = parts["box"]
    assert (~box.valid).sum() == 5 and not box.valid[bad].any()
    assert np.all(box.labels[bad] == -1) and not box.rest_mask[bad].any()
    assert box.n_parts == 1 and any("left out" in s for s in box.notes)
    assert np.isfinite(box.means).all()
    gt = objs["box"]["gt_part"]
    assert _iou(box.masks[0], (gt == BOX_TOP) & box.valid) > 0.7


def test_extract_bad_shapes_and_times():
    objs, t = place_demo(seed=0, n_box=300, n_cup=200)
    with pytest.raises(ValueError, match="pose has"):
        _extract(objs, t[:-1])
    bad = {**objs, "cup": {**objs["cup"], "normals": objs["cup"]["normals"][:, :2]}}
    with pytest.raises(ValueError, match="normals must have shape"):
        _extract(bad, t)
    with pytest.raises(ValueError, match="non-decreasing"):
        _extract(objs, t[::-1].copy())
    zero = {**objs, "cup": {**objs["cup"], "normals": np.zeros_like(objs["cup"]["normals"])}}
    with pytest.raises(ValueError, match="zero length"):
        _extract(zero, t)
    shifted = {**objs, "cup": {**objs["cup"], "time": objs["cup"]["time"] + 0.5}}
    with pytest.raises(ValueError, match="time stamps differ"):
        _extract(shifted)
    with pytest.raises(ValueError, match="non-empty"):
        _extract({}, t)
    with pytest.raises(ValueError, match="mode"):
        _extract(objs, t, mode="magic")
    with pytest.raises(ValueError, match="distance"):
        PartConfig(distance=0.0)
    with pytest.raises(ValueError, match="nan_policy"):
        PartConfig(nan_policy="ignore")


def test_extract_single_object_is_flagged():
    objs, t = place_demo(seed=0, n_box=300, n_cup=200)
    with pytest.warns(PerceptionWarning) as record:
        parts = extract_parts({"box": objs["box"]}, t)
    messages = [str(w.message) for w in record]
    assert any("single object" in m for m in messages)
    assert any("box: never interacts" in m for m in messages)
    assert parts["box"].n_parts == 0 and not parts["box"].interacted


def test_extract_accepts_track_objects():
    objs, t = place_demo(seed=0, n_box=500, n_cup=300, distractor=False)

    @dataclasses.dataclass
    class Track:  # the dataset's ObjectTrack has exactly these fields
        points: np.ndarray
        normals: np.ndarray
        pose: np.ndarray
        time: np.ndarray
        gt_part: np.ndarray

    tracks = {k: Track(**v) for k, v in objs.items()}
    a, b = _extract(tracks), _extract(objs, t)
    assert np.array_equal(a["box"].labels, b["box"].labels)

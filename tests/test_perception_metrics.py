"""The part metric against affordance regions, on hand-built clouds whose scores are known by
construction; and GrabCut's graph without edges through thin walls."""

from __future__ import annotations

import numpy as np
import pytest

from skillprior.perception.grabcut import grabcut, grabcut_features, potts_edges
from skillprior.perception.local_features import knn_graph, point_features
from skillprior.perception.metrics import as_masks, score_parts
from skillprior.perception.part_sets import PartConfig

# --------------------------------------------------------------------------------------------
# score_parts by hand


def test_scores_known_by_construction():
    """10 points; affordance part 0 = points 0-3, part 1 = points 6-7; extracted part A =
    points 0-2 and 4-5 (3 of 4 gt points, 2 stray), part B = points 6-8.
    A vs 0: inter 3, union 6 -> IoU 1/2, precision 3/5, recall 3/4.
    B vs 1: inter 2, union 3 -> IoU 2/3, precision 2/3, recall 1."""
    aff = np.array([0, 0, 0, 0, -1, -1, 1, 1, -1, -1])
    ext = np.zeros((2, 10), bool)
    ext[0, [0, 1, 2, 4, 5]] = True
    ext[1, [6, 7, 8]] = True
    s = score_parts(ext, aff)
    np.testing.assert_allclose(s.iou, [1 / 2, 2 / 3])
    np.testing.assert_allclose(s.precision, [3 / 5, 2 / 3])
    np.testing.assert_allclose(s.recall, [3 / 4, 1.0])
    assert s.matched.tolist() == [0, 1] and s.extra_parts == 0
    assert s.mean_iou == pytest.approx((1 / 2 + 2 / 3) / 2)
    # the same parts in the other order are assigned the same way (one-to-one, not by index)
    s2 = score_parts(ext[::-1], aff)
    np.testing.assert_allclose(s2.iou, s.iou)
    assert s2.matched.tolist() == [1, 0]
    # labels give the same as masks
    lab = np.full(10, -1)
    lab[ext[0]] = 0
    lab[ext[1]] = 1
    np.testing.assert_allclose(score_parts(lab, aff).iou, s.iou)


def test_one_extracted_part_serves_one_affordance_part():
    """One extracted part covering both affordance parts: it is assigned to the one it overlaps
    best (part 0: 4 of 6 points -> IoU 4/6), the other is missed (0), not scored twice."""
    aff = np.array([0, 0, 0, 0, 1, 1])
    s = score_parts(np.ones((1, 6), bool), aff)
    np.testing.assert_allclose(s.iou, [4 / 6, 0.0])
    np.testing.assert_allclose(s.recall, [1.0, 0.0])
    assert s.matched.tolist() == [0, -1]


def test_a_missed_part_scores_zero():
    aff = np.array([-1, 0, 0, -1])
    for empty in (np.zeros((0, 4), bool), np.full(4, -1)):
        s = score_parts(empty, aff)
        assert s.iou.tolist() == [0.0] and s.precision.tolist() == [0.0]
        assert s.recall.tolist() == [0.0] and s.matched.tolist() == [-1]
    # a part disjoint from the affordance part is a miss too (and an extra part)
    s = score_parts(np.array([[True, False, False, True]]), aff)
    assert s.iou.tolist() == [0.0] and s.matched.tolist() == [-1] and s.extra_parts == 1


def test_the_whole_object_scores_its_share():
    """The whole object as the part: IoU = precision = |G| / P, recall 1; on a cup whose
    bottom is 10 % of its points that is 0.1."""
    aff = np.full(200, -1)
    aff[:20] = 0
    s = score_parts(np.ones((1, 200), bool), aff)
    assert s.iou[0] == pytest.approx(0.1) and s.precision[0] == pytest.approx(0.1)
    assert s.recall[0] == 1.0


def test_bad_inputs_are_named():
    aff = np.array([0, 0, -1])
    with pytest.raises(ValueError, match="shape"):
        score_parts(np.ones((1, 4), bool), aff)
    with pytest.raises(ValueError, match="no point"):
        score_parts(np.ones((1, 3), bool), aff, n_affordance=2)
    with pytest.raises(ValueError, match="at least one affordance part"):
        score_parts(np.ones((1, 3), bool), np.full(3, -1))
    with pytest.raises(ValueError, match="int"):
        score_parts(np.ones((1, 3), bool), aff.astype(float))
    with pytest.raises(ValueError, match="-1"):
        score_parts(np.ones((1, 3), bool), np.array([0, -2, 0]))
    assert as_masks(np.array([1, -1, 1]), 3).tolist() == [[False, False, False],
                                                          [True, False, True]]


# --------------------------------------------------------------------------------------------
# Thin walls


def test_potts_edges_drop_only_opposing_pairs():
    n = np.array([[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0], [0, 0.6, 0.8]])
    e = np.array([[0, 1], [0, 2], [0, 3], [1, 3], [2, 3]])
    # dots: -1, 0, 0.8, -0.8, 0
    assert potts_edges(e, n).tolist() == [[0, 2], [0, 3], [2, 3]]
    assert potts_edges(e, n, min_dot=-1.0).tolist() == e.tolist()
    with pytest.raises(ValueError, match="min_dot"):
        potts_edges(e, n, min_dot=2.0)
    with pytest.raises(ValueError, match="out of range"):
        potts_edges(np.array([[0, 9]]), n)


def voxel_bowl():
    """The catalogue bowl as the fused clouds see it: dense surface samples (exact normals)
    averaged into 5 mm voxels (mean normal per voxel; voxels whose normals cancel, straddling
    the 4 mm wall, are left out), each voxel labelled by its nearest sample's part."""
    from scipy.spatial import cKDTree

    from skillprior.point_clouds import voxel_downsample
    from skillprior.sim.world.objects import make_object

    model = make_object("bowl")
    p, n, lab = model.sample_points(80_000, np.random.default_rng(0))
    vp, vn = voxel_downsample(p, 0.005, n)
    length = np.linalg.norm(vn, axis=1)
    keep = length > 0.3
    vl = lab[cKDTree(p).query(vp[keep])[1]]
    return vp[keep], vn[keep] / length[keep, None], vl, list(model.part_names)


def test_grabcut_does_not_leak_through_a_thin_wall():
    """Seeded on an arc of the bowl's rim and inner lip (where a bottle's opening touches it),
    the part must not take the outer wall: the inner and the outer surface lie one voxel apart,
    joined by kNN edges with opposing normals. With the full graph it does (hundreds of outer
    points); without the opposing edges it keeps out (a few points at most)."""
    pts, nrm, lab, names = voxel_bowl()
    outer = np.isin(lab, [names.index("outside"), names.index("outer_lip")])
    inner = np.isin(lab, [names.index("inside"), names.index("inner_lip")])
    seed = (np.abs(np.arctan2(pts[:, 1], pts[:, 0])) < 0.3) & np.isin(
        lab, [names.index("rim"), names.index("inner_lip")])
    X = grabcut_features(point_features(pts, nrm, k=16))
    edges = knn_graph(pts, k=8)
    thin = potts_edges(edges, nrm)
    assert 0.2 * len(edges) < len(edges) - len(thin)  # many edges cross the wall
    old = grabcut(X, edges, seed).labels
    new = grabcut(X, thin, seed).labels
    assert (old & outer).sum() > 0.2 * outer.sum()  # the full graph leaks
    assert (new & outer).sum() <= 0.01 * outer.sum()
    assert (new & inner).sum() > seed.sum()  # the part still grows on its own side
    assert PartConfig().potts_normal_dot == -0.5  # and extraction uses the cut graph


def test_an_unobserved_part_scores_zero_only_when_allowed():
    # part 1 has no point in the cloud (a model that never saw it); part 0 is found exactly
    aff = np.array([0, 0, -1, -1])
    found = np.array([[1, 1, 0, 0]], bool)
    with pytest.raises(ValueError, match="no point"):
        score_parts(found, aff, n_affordance=2)
    s = score_parts(found, aff, n_affordance=2, allow_empty=True)
    assert s.iou.tolist() == [1.0, 0.0] and s.matched.tolist() == [0, -1]
    assert s.recall.tolist() == [1.0, 0.0] and s.extra_parts == 0
    # the empty part must not steal the only extracted part from the real one
    s = score_parts(np.array([[1, 0, 0, 0]], bool), aff, n_affordance=2, allow_empty=True)
    assert s.matched.tolist() == [0, -1] and s.iou[0] == pytest.approx(0.5)

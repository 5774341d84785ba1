"""The part extraction's fast paths give what their plain definitions give.

`edge_normals`' emptiness test runs for all candidates in one ball search, `interacting_points`
tests an edge normal only on the pairs that hold one, and a task's demos may be extracted in
worker processes: each is checked here against a direct implementation of its rule (a loop
per point, every pair of points, one process), with inputs that exercise every branch.
"""

import warnings

import numpy as np
import pytest
from scipy.spatial import cKDTree

from skillprior.perception.interactions import interacting_points
from skillprior.perception.local_features import edge_normals
from skillprior.perception.task_parts import WORKERS_ENV, extract_task_parts, part_workers
from skillprior.sim import fake


def _edge_normals_by_point(pts, radius=0.015, max_thickness=0.002, min_shift=0.3):
    """The rule of `edge_normals` point by point (its loop before the ball searches were merged)."""
    tree = cKDTree(pts)
    out = np.zeros_like(pts)
    for i, nb in enumerate(tree.query_ball_point(pts, radius)):
        if len(nb) < 4:
            continue
        q = pts[nb]
        c = q.mean(axis=0)
        evals, evecs = np.linalg.eigh((q - c).T @ (q - c) / len(nb))
        sd = np.sqrt(np.clip(evals, 0, None))
        if sd[0] > max_thickness:
            continue
        off = pts[i] - c
        inside = (off @ evecs[:, 2]) * evecs[:, 2]
        if sd[1] > max_thickness:
            inside = inside + (off @ evecs[:, 1]) * evecs[:, 1]
        length = np.linalg.norm(inside)
        if length <= min_shift * radius:
            continue
        u = inside / length
        far = pts[tree.query_ball_point(pts[i], 2 * radius)] - pts[i]
        dist = np.linalg.norm(far, axis=1)
        if np.any((dist > 0.4 * radius) & (far @ u > 0.5 * dist)):
            continue
        out[i] = u
    return out


def _sheet_and_rod(seed):
    """A 10 x 4 cm sheet at 5 mm (edges all round), a rod (ends), a jittered box corner."""
    rng = np.random.default_rng(seed)
    g = np.arange(0, 0.1001, 0.005)
    sx, sy = np.meshgrid(g, g[:9], indexing="ij")
    sheet = np.stack([sx.ravel(), sy.ravel(), np.zeros(sx.size)], 1)
    rod = np.stack([np.arange(0, 0.08, 0.005), np.full(16, 0.2), np.full(16, 0.05)], 1)
    box = rng.uniform(0, 0.06, (600, 3)) * np.array([1, 1, 0.05]) + np.array([0.3, 0, 0])
    return np.concatenate([sheet, rod, box]) + rng.normal(0, 2e-4, (sheet.shape[0] + 616, 3))


@pytest.mark.parametrize("seed", range(3))
def test_edge_normals_match_the_rule_point_by_point(seed):
    pts = _sheet_and_rod(seed)
    got = edge_normals(pts)
    ref = _edge_normals_by_point(pts)
    on_edge = np.abs(ref).sum(axis=1) > 0
    assert on_edge.sum() > 20  # the sheet's rim and the rod's ends are found
    assert not on_edge.all()
    np.testing.assert_allclose(got, ref, atol=1e-12)
    np.testing.assert_array_equal(np.abs(got).sum(axis=1) > 0, on_edge)


def _interacting_by_pair(pa, na, pb, nb, distance, normal_dot, ea=None, eb=None):
    """Every pair of points: within ``distance`` and some real normal combination below
    ``normal_dot`` (a zero row is no normal)."""
    d = np.linalg.norm(pa[:, None] - pb[None], axis=2) <= distance
    side_a = [na] + ([ea] if ea is not None else [])
    side_b = [nb] + ([eb] if eb is not None else [])
    opp = np.zeros(d.shape, bool)
    for u in side_a:
        for v in side_b:
            real = (np.abs(u).sum(1) > 0)[:, None] & (np.abs(v).sum(1) > 0)[None]
            opp |= real & (u @ v.T < normal_dot)
    return (d & opp).any(axis=1)


def _unit(x):
    return x / np.linalg.norm(x, axis=1, keepdims=True)


@pytest.mark.parametrize("seed", range(4))
def test_interacting_points_match_every_pair(seed):
    rng = np.random.default_rng(seed)
    pa, pb = rng.uniform(0, 0.1, (300, 3)), rng.uniform(0.05, 0.15, (250, 3))
    na, nb = _unit(rng.normal(size=(300, 3))), _unit(rng.normal(size=(250, 3)))
    ea, eb = np.zeros((300, 3)), np.zeros((250, 3))
    ea[rng.choice(300, 30, replace=False)] = _unit(rng.normal(size=(30, 3)))
    eb[rng.choice(250, 20, replace=False)] = _unit(rng.normal(size=(20, 3)))
    na[:5] = 0.0  # rows without a model normal never oppose through it
    for edges in ((None, None), (ea, None), (None, eb), (ea, eb)):
        for dot in (-0.5, 0.2):
            got = interacting_points(pa, na, pb, nb, 0.02, dot, edges_a=edges[0],
                                     edges_b=edges[1])
            ref = _interacting_by_pair(pa, na, pb, nb, 0.02, dot, *edges)
            assert 0 < ref.sum() < ref.size
            np.testing.assert_array_equal(got, ref)
    # the edge normals add interactions that the model normals alone miss
    assert (interacting_points(pa, na, pb, nb, 0.02, -0.5, edges_a=ea, edges_b=eb).sum()
            > interacting_points(pa, na, pb, nb, 0.02, -0.5).sum())


def test_workers_give_the_parts_and_warnings_of_one_process():
    data = fake.fake_task("place", n_per_set=2, n_sets=1)
    with warnings.catch_warnings(record=True) as one_rec:
        warnings.simplefilter("always")
        one = extract_task_parts(data, workers=1)
    with warnings.catch_warnings(record=True) as two_rec:
        warnings.simplefilter("always")
        two = extract_task_parts(data, workers=2)
    assert [str(w.message) for w in one_rec] == [str(w.message) for w in two_rec]
    assert one.report.summary() == two.report.summary()
    for a, b in zip(one.matched, two.matched, strict=True):
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(a[k].labels, b[k].labels)
            np.testing.assert_array_equal(a[k].means, b[k].means)
            assert len(a[k].estimates) == len(b[k].estimates)
    assert any(ps.n_parts for demo in one.matched for ps in demo.values())


def test_part_workers_reads_the_variable_and_refuses_bad_counts(monkeypatch):
    monkeypatch.setenv(WORKERS_ENV, "3")
    assert part_workers() == 3
    assert part_workers(n_demos=2) == 2
    assert part_workers(1, n_demos=10) == 1
    monkeypatch.setenv(WORKERS_ENV, "two")
    with pytest.raises(ValueError, match=WORKERS_ENV):
        part_workers()
    monkeypatch.delenv(WORKERS_ENV)
    assert 1 <= part_workers() <= 2
    with pytest.raises(ValueError, match="at least 1"):
        part_workers(0)

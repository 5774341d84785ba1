"""Table-top segmentation of a head-Kinect cloud: the table's plane, and the objects above it.

From the cloud alone (no simulator ids), in the robot's ``base_link`` frame:

1. **Crop** to the workspace box in front of the robot (:attr:`SegmentationConfig.workspace`)
   and downsample to ``voxel`` (one point per occupied voxel, the mean).
2. **Table plane** by RANSAC (``ransac_iterations`` random triples, seeded): the plane with
   the most points within ``plane_distance``, among planes whose normal is within
   ``max_tilt_deg`` of the base's z axis (the robot knows where up is), refined by least
   squares on its inliers; its normal points up. (The standard table-top set-up, cf. PCL's
   ``SACSegmentation`` with ``SACMODEL_PERPENDICULAR_PLANE``.)
3. **Objects**: points between ``min_height`` and ``max_height`` above the plane whose foot
   lies inside the table (the 2D convex hull of the plane's inliers), clustered by
   scikit-learn's DBSCAN (``dbscan_eps``, ``dbscan_min_samples``) on the downsampled points;
   clusters of fewer than ``min_cluster_voxels`` voxels are dropped. Every input point gets its
   voxel's cluster.

Pixels to ignore can be given as ``exclude`` (e.g. the robot's own body, which a real robot
removes with a self filter from its model and joint states before segmenting).

Scoring (the simulator's ids, used only here): :func:`segmentation_iou` matches clusters to the
true objects one-to-one (Hungarian, maximising the summed IoU, scipy's
``linear_sum_assignment``) and reports each object's IoU (pixels of its cluster vs pixels whose
sensed surface is the object; 0 for an object left unmatched). Two touching objects make one
cluster, and one of them then scores low: the metric can come out badly.

API
---
* ``segment_table_top(points, valid, config=None, *, exclude=None, rng=None)
  -> TableTopSegmentation``; ``points`` (H, W, 3) (or (N, 3)), ``valid`` (H, W) (or (N,)).
* ``segmentation_iou(labels, truth, object_ids, valid) -> SegmentationScore``.
* ``name_clusters(segmentation, expected, max_distance) -> {name: cluster or -1}``:
  which cluster is which object, by the nearest expected position (Hungarian on the distance
  between cluster centroids and ``expected`` positions; the user naming the objects).
* ``name_by_seeds(segmentation, points, seeds, max_distance, exclude=()) -> {name: cluster
  or -1}``: the same from seeds a user gives: a point clicked on or in each object (by its
  distance to a cluster's nearest point) or a box around it (the cluster with the most points
  inside).
* ``clusters_in_box(segmentation, points, box) -> [cluster, ...]``: the clusters with points
  inside a box, the most first.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import ConvexHull, cKDTree

__all__ = [
    "SegmentationConfig",
    "SegmentationScore",
    "TableTopSegmentation",
    "clusters_in_box",
    "clusters_within",
    "fit_plane_ransac",
    "name_by_seeds",
    "name_clusters",
    "segment_table_top",
    "segmentation_iou",
]


@dataclass(frozen=True)
class SegmentationConfig:
    """Settings of :func:`segment_table_top` (metres, degrees).

    Rules behind the defaults (fixed from the sensor model, not from a benchmark): ``voxel``
    is the object models' 5 mm; ``plane_distance`` 1 cm is about three times the noise of the
    Kinect model on the table at 1.2 m (σ_z 2.4 mm, quantisation step 4 mm); ``min_height``
    is the same 1 cm (a point higher than that is not the table); ``dbscan_eps`` 1.2 cm lets a
    cluster bridge one dropped pixel row at 1.2 m (2.1 mm apart) several times over but not the
    3 cm gap the tasks leave between objects; ``min_cluster_voxels`` 30 (about 7.5 cm² of
    surface) drops specks.
    """

    workspace: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (0.3, -1.0, 0.3), (1.6, 1.0, 1.5))
    voxel: float = 0.005
    plane_distance: float = 0.01
    max_tilt_deg: float = 10.0
    ransac_iterations: int = 200
    min_height: float = 0.01
    max_height: float = 0.5
    dbscan_eps: float = 0.012
    dbscan_min_samples: int = 8
    min_cluster_voxels: int = 30

    def __post_init__(self) -> None:
        lo, hi = (np.asarray(c, float) for c in self.workspace)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(lo < hi):
            raise ValueError(f"SegmentationConfig.workspace must be ((3,), (3,)) low < high "
                             f"corners, got {self.workspace!r}")
        for name in ("voxel", "plane_distance", "max_height", "dbscan_eps"):
            if not getattr(self, name) > 0:
                raise ValueError(f"SegmentationConfig.{name} must be > 0, got "
                                 f"{getattr(self, name)!r}")
        if not 0 <= self.min_height < self.max_height:
            raise ValueError(f"SegmentationConfig: need 0 <= min_height < max_height, got "
                             f"{self.min_height!r}, {self.max_height!r}")
        if not 0 < self.max_tilt_deg <= 90:
            raise ValueError(f"SegmentationConfig.max_tilt_deg must be in (0, 90], got "
                             f"{self.max_tilt_deg!r}")
        for name in ("ransac_iterations", "dbscan_min_samples", "min_cluster_voxels"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"SegmentationConfig.{name} must be an integer >= 1, got {v!r}")


@dataclass(frozen=True)
class TableTopSegmentation:
    """The result of :func:`segment_table_top`.

    ``plane`` (4,): unit normal n (pointing up) and offset d, a point's height above the table
    being ``n · p + d``; ``labels``: shaped like ``valid``, the cluster (0 .. C − 1) of each
    point, −1 for everything else (table, background, excluded, DBSCAN noise); ``table``: same
    shape, bool, the plane's inliers; ``centroids`` (C, 3) and ``sizes`` (C,) points per
    cluster.
    """

    plane: np.ndarray
    labels: np.ndarray
    table: np.ndarray
    centroids: np.ndarray
    sizes: np.ndarray

    @property
    def n_clusters(self) -> int:
        return len(self.sizes)

    def cluster_points(self, points: np.ndarray, cluster: int) -> np.ndarray:
        """(P, 3) the points (the ``points`` segmented) of one cluster."""
        return np.asarray(points)[self.labels == cluster]


@dataclass(frozen=True)
class SegmentationScore:
    """Per object: ``iou`` (name → IoU, 0 if unmatched) and ``cluster`` (name → matched
    cluster or −1); ``matrix`` (objects × clusters) the IoUs, objects in ``names`` order."""

    iou: dict[str, float]
    cluster: dict[str, int]
    matrix: np.ndarray
    names: tuple[str, ...] = field(default=())

    @property
    def mean_iou(self) -> float:
        return float(np.mean(list(self.iou.values()))) if self.iou else float("nan")


def _voxel_keys(points: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """(Q, 3) the mean point per occupied voxel, and (P,) each point's voxel index."""
    keys = np.floor(points / voxel).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]  # one int64 per voxel
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    # per voxel, the points summed in input order (what np.add.at gives, bit for bit)
    sums = np.stack([np.bincount(inverse, weights=points[:, i], minlength=len(counts))
                     for i in range(3)], axis=1)
    return sums / counts[:, None], inverse


def fit_plane_ransac(points: np.ndarray, distance: float, iterations: int,
                     rng: np.random.Generator, max_tilt_deg: float = 90.0,
                     score_points: int = 5000) -> np.ndarray:
    """(4,) the plane (unit normal n with n_z >= 0, offset d) with the most points of
    ``points`` (P, 3) within ``distance``, among planes tilted at most ``max_tilt_deg`` from
    the z axis, refined by least squares (SVD) on its inliers (all points). Candidates are
    counted on ``score_points`` random points. ValueError if none is found."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 3:
        raise ValueError(f"fit_plane_ransac: need at least 3 points, got {len(points)}")
    min_nz = math.cos(math.radians(max_tilt_deg))
    triples = rng.integers(0, len(points), size=(iterations, 3))
    a, b, c = points[triples[:, 0]], points[triples[:, 1]], points[triples[:, 2]]
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 1e-12
    n[ok] /= norm[ok, None]
    n *= np.where(n[:, 2:3] < 0, -1.0, 1.0)
    ok &= n[:, 2] >= min_nz - 1e-12
    if not ok.any():
        raise ValueError("fit_plane_ransac: no candidate plane within the tilt limit")
    n, a = n[ok], a[ok]
    d = -np.einsum("ij,ij->i", n, a)
    # candidates are scored on a random subset (the count's relative error ~ 1/sqrt(size))
    score = points if len(points) <= score_points else points[
        rng.choice(len(points), score_points, replace=False)]
    best, best_count = None, -1
    for chunk in range(0, len(n), 50):  # (chunk, P) distances, 50 planes at a time
        dist = np.abs(score @ n[chunk:chunk + 50].T + d[chunk:chunk + 50])
        counts = (dist <= distance).sum(axis=0)
        i = int(np.argmax(counts))
        if counts[i] > best_count:
            best_count, best = int(counts[i]), chunk + i
    inliers = np.abs(points @ n[best] + d[best]) <= distance
    centre = points[inliers].mean(axis=0)
    _, _, vt = np.linalg.svd(points[inliers] - centre, full_matrices=False)
    normal = vt[-1] * (1.0 if vt[-1][2] >= 0 else -1.0)
    return np.concatenate([normal, [-normal @ centre]])


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    """(2, 3) two unit vectors spanning the plane of ``normal``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(normal, e1)])


def segment_table_top(points: np.ndarray, valid: np.ndarray,
                      config: SegmentationConfig | None = None, *,
                      exclude: np.ndarray | None = None,
                      rng: np.random.Generator | None = None) -> TableTopSegmentation:
    """Segment a cloud into the table and the objects on it (see the module docstring).

    ``points``: (H, W, 3) (organised, e.g. ``Frame.points``) or (N, 3), in ``base_link``;
    ``valid``: (H, W) or (N,) bool, points with a depth return; ``exclude``: same shape, bool,
    points to ignore; ``rng``: for RANSAC (default ``default_rng(0)``).
    """
    from sklearn.cluster import DBSCAN

    cfg = config or SegmentationConfig()
    rng = rng if rng is not None else np.random.default_rng(0)
    points = np.asarray(points, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool)
    if points.shape != (*valid.shape, 3):
        raise ValueError(f"points must have shape valid.shape + (3,) = {(*valid.shape, 3)}, "
                         f"got {points.shape}")
    use = valid.copy()
    if exclude is not None:
        exclude = np.asarray(exclude, dtype=bool)
        if exclude.shape != valid.shape:
            raise ValueError(f"exclude must have shape {valid.shape}, got {exclude.shape}")
        use &= ~exclude
    flat = points.reshape(-1, 3)
    use = use.reshape(-1)
    lo, hi = (np.asarray(c, float) for c in cfg.workspace)
    use &= np.all((flat >= lo) & (flat <= hi), axis=1) & np.all(np.isfinite(flat), axis=1)
    idx = np.flatnonzero(use)
    if len(idx) < 3:
        raise ValueError(f"segment_table_top: only {len(idx)} valid points inside the workspace "
                         f"{cfg.workspace}")
    p = flat[idx]
    vox, inverse = _voxel_keys(p, cfg.voxel)
    plane = fit_plane_ransac(vox, cfg.plane_distance, cfg.ransac_iterations, rng,
                             cfg.max_tilt_deg)
    n, d = plane[:3], plane[3]
    height = vox @ n + d
    on_table = np.abs(height) <= cfg.plane_distance

    basis = _plane_basis(n)
    in_plane = vox @ basis.T
    hull = ConvexHull(in_plane[on_table])  # equations: A x + b <= 0 inside
    above = (height > cfg.min_height) & (height <= cfg.max_height)
    # the hull test only where the height fits (the same arithmetic per point, on ~5 % of them)
    candidates = np.flatnonzero(above)
    inside = np.all(in_plane[candidates] @ hull.equations[:, :2].T + hull.equations[:, 2]
                    <= 1e-9, axis=1)
    above[candidates[~inside]] = False

    vox_label = np.full(len(vox), -1, dtype=np.int64)
    sizes, centroids = [], []
    if above.sum() >= cfg.dbscan_min_samples:
        raw = DBSCAN(eps=cfg.dbscan_eps, min_samples=cfg.dbscan_min_samples).fit_predict(
            vox[above])
        keep = [k for k in range(raw.max() + 1) if (raw == k).sum() >= cfg.min_cluster_voxels]
        # clusters numbered by decreasing size (deterministic)
        keep.sort(key=lambda k: (-(raw == k).sum(), k))
        where = np.flatnonzero(above)
        for new, k in enumerate(keep):
            vox_label[where[raw == k]] = new
    point_label = vox_label[inverse]
    labels = np.full(flat.shape[0], -1, dtype=np.int64)
    labels[idx] = point_label
    table = np.zeros(flat.shape[0], dtype=bool)
    table[idx] = on_table[inverse]
    for k in range(int(vox_label.max()) + 1):
        members = p[point_label == k]
        sizes.append(len(members))
        centroids.append(members.mean(axis=0))
    return TableTopSegmentation(
        plane=plane, labels=labels.reshape(valid.shape), table=table.reshape(valid.shape),
        centroids=np.asarray(centroids, dtype=np.float64).reshape(-1, 3),
        sizes=np.asarray(sizes, dtype=np.int64))


def segmentation_iou(labels: np.ndarray, truth: np.ndarray, object_ids: Mapping[str, int],
                     valid: np.ndarray) -> SegmentationScore:
    """Each object's IoU under the best one-to-one matching of clusters to objects.

    ``labels``: cluster per pixel (−1: none); ``truth``: the true entity id per pixel (the
    surface the pixel sensed); ``object_ids``: object name → its id; ``valid``: pixels with a
    return (only those count). Objects with no pixel and no matched cluster get IoU 0.
    """
    labels = np.asarray(labels)
    truth = np.asarray(truth)
    valid = np.asarray(valid, dtype=bool)
    if labels.shape != valid.shape or truth.shape != valid.shape:
        raise ValueError(f"labels {labels.shape}, truth {truth.shape} and valid {valid.shape} "
                         "must have one shape")
    names = tuple(object_ids)
    lab = labels[valid]
    tru = truth[valid]
    n_clusters = int(lab.max()) + 1 if lab.size and lab.max() >= 0 else 0
    matrix = np.zeros((len(names), n_clusters))
    cl_sizes = np.bincount(lab[lab >= 0], minlength=n_clusters)
    for i, name in enumerate(names):
        is_obj = tru == int(object_ids[name])
        inter = np.bincount(lab[is_obj & (lab >= 0)], minlength=n_clusters)
        union = is_obj.sum() + cl_sizes - inter
        matrix[i] = np.divide(inter, union, out=np.zeros(n_clusters), where=union > 0)
    iou = {name: 0.0 for name in names}
    cluster = {name: -1 for name in names}
    if n_clusters and names:
        rows, cols = linear_sum_assignment(matrix, maximize=True)
        for r, c in zip(rows, cols, strict=True):
            if matrix[r, c] > 0:
                iou[names[r]] = float(matrix[r, c])
                cluster[names[r]] = int(c)
    return SegmentationScore(iou=iou, cluster=cluster, matrix=matrix, names=names)


def name_clusters(segmentation: TableTopSegmentation, expected: Mapping[str, np.ndarray],
                  max_distance: float) -> dict[str, int]:
    """Object name → the cluster whose centroid is matched to its ``expected`` position ((3,)
    in ``base_link``; one-to-one, Hungarian on the distances), or −1 if none lies within
    ``max_distance``."""
    names = list(expected)
    out = {name: -1 for name in names}
    if not names or segmentation.n_clusters == 0:
        return out
    ref = np.stack([np.asarray(expected[n], dtype=np.float64).reshape(3) for n in names])
    dist = np.linalg.norm(ref[:, None, :] - segmentation.centroids[None, :, :], axis=-1)
    rows, cols = linear_sum_assignment(dist)
    for r, c in zip(rows, cols, strict=True):
        if dist[r, c] <= max_distance:
            out[names[r]] = int(c)
    return out


def clusters_within(segmentation: TableTopSegmentation, centre: np.ndarray,
                    max_distance: float) -> list[int]:
    """Every cluster whose centroid lies within ``max_distance`` of ``centre`` ((3,) in
    ``base_link``), nearest first; for a picture of one object alone on the table, where every
    segment near it is that object (a thin part, e.g. a screwdriver's shaft, can fall into a
    DBSCAN cluster of its own)."""
    if not max_distance >= 0:
        raise ValueError(f"max_distance must be >= 0, got {max_distance!r}")
    c = np.asarray(centre, dtype=np.float64).reshape(3)
    if segmentation.n_clusters == 0:
        return []
    dist = np.linalg.norm(segmentation.centroids - c[None, :], axis=1)
    order = np.argsort(dist, kind="stable")
    return [int(k) for k in order if dist[k] <= max_distance]


def clusters_in_box(segmentation: TableTopSegmentation, points: np.ndarray,
                    box: np.ndarray) -> list[int]:
    """Every cluster with points inside ``box`` ((2, 3) min and max corners, ``base_link``),
    the most points inside first; ``points``: the (H, W, 3) points the segmentation labelled."""
    lo, hi = _box(box, "box")
    counts = []
    for c in range(segmentation.n_clusters):
        p = segmentation.cluster_points(points, c)
        n = int(np.sum(np.all((p >= lo) & (p <= hi), axis=1)))
        if n:
            counts.append((-n, c))
    return [c for _, c in sorted(counts)]


def _box(box: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    b = np.asarray(box, dtype=np.float64)
    if b.shape != (2, 3) or not np.isfinite(b).all() or not (b[0] < b[1]).all():
        raise ValueError(f"{what}: a box is (2, 3) finite min and max corners, min below max "
                         f"on every axis; got {b.tolist()}")
    return b[0], b[1]


def name_by_seeds(segmentation: TableTopSegmentation, points: np.ndarray,
                  seeds: Mapping[str, np.ndarray], max_distance: float,
                  exclude: Sequence[int] = ()) -> dict[str, int]:
    """Object name → the cluster its seed names, a seed being (3,) a point on or in the object
    (what a user clicks) or (2, 3) an axis-aligned box around it (min and max corners; both
    ``base_link``); ``points``: the (H, W, 3) points the segmentation labelled; clusters in
    ``exclude`` are no one's.

    A box names the cluster with the most points inside it; a box holding no cluster's point,
    or two boxes naming the same cluster, raise ValueError naming the objects, and two objects'
    boxes may not overlap. The points are then matched one-to-one (Hungarian) to the other
    clusters on each seed's distance to each cluster's nearest point, −1 where none lies within
    ``max_distance``."""
    out: dict[str, int] = {}
    shapes = {name: np.shape(seeds[name]) for name in seeds}
    bad = {n: sh for n, sh in shapes.items() if sh not in ((3,), (2, 3))}
    if bad:
        raise ValueError(f"seeds: each is a point (3,) or a box (2, 3), got the shapes {bad}")
    boxes = {n: _box(seeds[n], f"seeds[{n!r}]") for n, sh in shapes.items() if sh == (2, 3)}
    names = list(boxes)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if (np.maximum(boxes[a][0], boxes[b][0]) < np.minimum(boxes[a][1], boxes[b][1])).all():
                raise ValueError(f"seeds: the boxes of {a!r} and {b!r} overlap (each box must "
                                 "hold one object)")
    taken: dict[int, str] = {}
    excluded = {int(c) for c in exclude}
    for name, box in boxes.items():
        inside = [c for c in clusters_in_box(segmentation, points, np.stack(box))
                  if c not in excluded]
        if not inside:
            raise ValueError(f"seeds: the box of {name!r} holds no segment's point (min "
                             f"{box[0].tolist()}, max {box[1].tolist()})")
        if inside[0] in taken:
            raise ValueError(f"seeds: the boxes of {taken[inside[0]]!r} and {name!r} name the "
                             f"same segment")
        taken[inside[0]] = name
        out[name] = inside[0]
    point_seeds = {n: seeds[n] for n in seeds if n not in boxes}
    out.update(_name_by_points(segmentation, points, point_seeds, max_distance,
                               [*excluded, *taken]))
    return {name: out[name] for name in seeds}


def _name_by_points(segmentation: TableTopSegmentation, points: np.ndarray,
                    seeds: Mapping[str, np.ndarray], max_distance: float,
                    exclude: Sequence[int] = ()) -> dict[str, int]:
    """:func:`name_by_seeds` for seed points."""
    names = list(seeds)
    out = {name: -1 for name in names}
    keep = [c for c in range(segmentation.n_clusters) if c not in set(exclude)]
    if not names or not keep:
        return out
    ref = np.stack([np.asarray(seeds[n], dtype=np.float64).reshape(3) for n in names])
    if not np.isfinite(ref).all():
        raise ValueError(f"seeds must be finite points, got {ref.tolist()}")
    dist = np.stack([cKDTree(segmentation.cluster_points(points, c)).query(ref)[0]
                     for c in keep], axis=1)
    rows, cols = linear_sum_assignment(dist)
    for r, c in zip(rows, cols, strict=True):
        if dist[r, c] <= max_distance:
            out[names[r]] = int(keep[c])
    return out

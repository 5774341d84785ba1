"""Affordance-bearing parts of objects from demonstrations (Kroemer & Sukhatme, Sec. III-A, V-A).

Pipeline per demonstration (`extract_parts`)
--------------------------------------------
1. Interactions. The trajectories are subsampled at 1 Hz (the first sample at or after each whole
   second from the start, plus the last sample, see below). In every kept frame and for every
   ordered pair of objects (A, B), a point of A interacts with B when it lies within 2 cm of a
   point of B and the inner product of the two points' normals, both in ``base_link``, is below
   -0.5 (`interacting_points`). Two additions of ours, both on by default:

   * Edge normals (``PartConfig.edge_normals``). A point on the rim of a thin sheet or at the end
     of a thin rod (`skillprior.perception.local_features.edge_normals`: a knife's cutting edge, a
     bowl's rim, a screwdriver's tip) also carries the outward edge direction as a normal, as the
     paper's models, "extruded" from one view, had faces there; a pair of points opposes when any
     of their normals do. Fused 5 mm-voxel clouds have only the sheet's own normals at such
     edges (across the blade, around the shaft), so without this no push or cut demo gave an
     interaction. GrabCut and the part Gaussians still use the model's normals.
   * The static environment (``extract_parts(..., environment=)``, e.g. the table from
     `skillprior.perception.environment`): each object is tested against these static clouds
     like against another object; they get no parts (they show up in ``interacts_with``). With
     ``PartConfig.ignore_resting_contact`` (default) the points of an object that touch the
     environment in the demo's first sample are its resting support and never interact with it:
     every object stands on the table, and only the contacts the demonstration makes count
     (the tilted box's supporting face at the end, Fig. 5e; a knife's edge on the table).
2. Part estimates. Each (frame, pair) that gives A at least ``min_interacting`` interacting points
   gives one 3D GrabCut estimate of A's part, seeded with those points
   (`skillprior.perception.grabcut`, on A's cloud in its own frame).
3. Clustering. The estimates of one object are clustered by spectral clustering over a
   Bhattacharyya kernel between Gaussians fitted to each estimate's positions and normals in the
   object frame (6-D, with 0.025 m and 0.25 added as standard deviations to the position and
   normal variances). The number of clusters (1 .. ``max_clusters``) maximising the mean
   intra-cluster minus the mean inter-cluster kernel value is kept (`_cluster_score`: the
   intra values are the clusters' diagonal blocks of the kernel matrix, diagonal included).
   A cluster's part holds the points present in more than half (``majority``) of the
   cluster's estimates.
4. The rest. Points in no part form the object's "rest" (label -1 in `PartSet.labels`); its
   Gaussian is kept (`PartSet.rest_mean`, `rest_cov`) and `PartSet.labels_with_rest` numbers it
   as part ``n_parts``. We keep it because the paper's features describe parts of whole objects
   and the matching needs a candidate to "replace" an undetected part (below); an object that
   never interacts is all rest.

Across the demonstrations of a task (`match_parts`)
--------------------------------------------------
For each object slot the mode of the number of parts over the demos is found; the prototype is
a demo with that many parts (the one with the most objects at their modes, first on ties; ties
of the mode itself go to the smaller count). Every other demo's parts are assigned to the
prototype's by the Hungarian method on the Bhattacharyya kernel; extra parts are dropped, and a
prototype part left without a partner is filled by the demo's most similar part or its rest (the
paper's "chose another part to replace the undetected parts"). `MatchReport` gives the fractions
of object instances with the mode number of parts, more and fewer (paper: 87.4 / 11.1 / 1.5 %).

API (P points of one object, T time steps, K parts)
---------------------------------------------------
* ``extract_parts(demo_objects, time=None, *, config=PartConfig(), mode="grabcut",
  environment=None) -> dict[name, PartSet]``. ``demo_objects[name]`` is a mapping or an object
  (the dataset's ``ObjectTrack``) with ``points`` (P, 3) and ``normals`` (P, 3) in the object
  frame, ``pose`` (T, 7) xyz + wxyz of the object in ``base_link``, ``time`` (T,) and optionally
  ``gt_part`` (P,) int. ``environment``: name -> ``points`` (Q, 3) and ``normals`` (Q, 3) of
  static surfaces in ``base_link`` (no parts of their own; `environment_clouds` of
  ``TaskData.attrs["environment"]`` gives a task file's table). ``time`` overrides the
  objects' own. ``mode="oracle"`` returns the ground-truth parts (every label >= 0 of
  ``gt_part``), ``"oracle_interacting"`` only those that interact (see `interacting_gt_parts`).
* ``PartSet``: ``labels`` (P,) int (-1 = no part), ``n_parts``, ``masks`` (K, P) bool, ``means``
  (K, 6) and ``covs`` (K, 6, 6) of [position, normal] in the object frame (regularised), ``rest_*``,
  ``interacted``, ``interacting`` (P,) bool (every seed point), ``estimates``, ``notes``.
* ``match_parts(demos: list[dict[name, PartSet]], by="key") -> (list[dict[name, PartSet]],
  MatchReport)``; ``by="order"`` pairs the objects of the demos by position (object sets whose
  names differ), ``"key"`` by name.
* ``part_iou(labels, gt_part, interacting=None) -> float``: the best-match IoU of each interacting
  gt part with any predicted part, averaged (`per_part_iou` gives them per gt part).
* ``bhattacharyya(mean1, cov1, mean2, cov2)`` / ``bhattacharyya_matrix`` and
  ``fit_part_gaussian(points, normals, mask)``; ``reorder_parts(ps, choice)`` selects, reorders or
  repeats parts (-1 = the rest).

Bad input
---------
Empty or tiny clouds (fewer than `skillprior.perception.local_features.MIN_POINTS` points), shape
mismatches, non-monotonic time, zero quaternions or zero normals raise ``ValueError``. Non-finite
points or normals raise by default (``PartConfig.nan_policy="raise"``); with ``"drop"`` those rows
are left out of every step, flagged in ``PartSet.valid`` and ``notes`` and warned about. An object
that never interacts gets ``interacted=False`` and no parts, with a `PerceptionWarning`; the
matching carries it as an object with zero parts and lists it in ``MatchReport.without_parts``.
Demos with different numbers of objects (or, with ``by="key"``, different names) raise.
"""

from __future__ import annotations

import dataclasses
import logging
import warnings
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree
from sklearn.cluster import SpectralClustering

from skillprior.geometry import quat_to_matrix
from skillprior.perception.grabcut import REFITS, UnaryCache, grabcut, grabcut_features, potts_edges
from skillprior.perception.local_features import MIN_POINTS, edge_normals, knn_graph, point_features

__all__ = [
    "MatchReport",
    "PartConfig",
    "PartEstimate",
    "PartSet",
    "PerceptionWarning",
    "bhattacharyya",
    "bhattacharyya_matrix",
    "cluster_estimates",
    "extract_parts",
    "fit_part_gaussian",
    "interacting_gt_parts",
    "interacting_points",
    "match_parts",
    "part_iou",
    "per_part_iou",
    "reorder_parts",
    "subsample_frames",
]

log = logging.getLogger(__name__)


class PerceptionWarning(UserWarning):
    """A flagged, non-fatal problem in part extraction (an object without parts, dropped rows)."""


def _warn(msg: str) -> None:
    log.debug(msg)  # shown as a warning: not logged twice
    warnings.warn(msg, PerceptionWarning, stacklevel=3)


@dataclass(frozen=True)
class PartConfig:
    """Parameters of the part extraction (defaults: the paper's values where it gives them)."""

    distance: float = 0.02  # m, interaction distance (paper)
    normal_dot: float = -0.5  # normals' inner product below this (paper)
    rate_hz: float = 1.0  # trajectory subsampling (paper)
    include_last_frame: bool = True  # ours: the end state (a placed object) is always looked at
    min_interacting: int = 3  # ours: fewer seed points than this give no estimate
    k_features: int = 16  # neighbourhood of the local geometric features
    k_graph: int = 8  # kNN graph of the GrabCut
    # ours: no Potts edge between points whose normals' inner product is below this (the two
    # sides of a thin wall; skillprior.perception.grabcut, "Thin walls"); None: the full graph
    potts_normal_dot: float | None = -0.5
    n_components: int = 3  # GMM components (paper)
    pairwise: float = 1.0  # Potts coefficient (paper)
    max_iter: int = 30  # GrabCut re-fit / re-cut rounds
    hard_seed: bool = True  # seed points stay in the part (see skillprior.perception.grabcut)
    min_weight: float = 0.1  # GMM components lighter than this are pruned (ibid.)
    # option: the unaries carry -log of each side's share of the points (the labelled mixture's
    # weights; skillprior.perception.grabcut, "Why small parts spread"); False: equal weights
    class_weights: bool = False
    # how the mixtures are re-fitted between cuts: "warm", Rother et al.'s GrabCut (one hard-EM
    # step from the previous mixtures), or "kmeans", a fresh k-means + EM fit per cut
    # (skillprior.perception.grabcut, "Re-fitting the mixtures": why "kmeans" is the default)
    refit: Literal["warm", "kmeans"] = "kmeans"
    position_resolution: float = 0.02  # m, GMM covariance floor on positions (ibid.)
    position_sigma: float = 0.025  # m, added to the part Gaussians' position std (paper)
    normal_sigma: float = 0.25  # added to their normal std (paper)
    max_clusters: int = 6
    majority: float = 0.5  # a part holds the points in more than this share of its estimates
    min_share: float = 0.1  # a gt part "interacts" with at least this share of the seed points
    nan_policy: Literal["raise", "drop"] = "raise"
    random_state: int = 0
    # ours: thin structures' edges carry their outward direction as a second normal in the
    # interaction test (skillprior.perception.local_features.edge_normals; see the module docstring)
    edge_normals: bool = True
    edge_radius: float = 0.015  # m, their neighbourhood
    edge_thickness: float = 0.002  # m, largest standard deviation across a thin structure
    edge_shift: float = 0.3  # centroid offset (share of edge_radius) that marks an edge
    # ours: an object's contacts with the static environment in the demo's first sample are its
    # resting support (every object stands on the table), not a demonstrated interaction
    ignore_resting_contact: bool = True

    def __post_init__(self) -> None:
        positive = ("distance", "rate_hz", "position_sigma", "normal_sigma",
                    "position_resolution", "edge_radius", "edge_thickness", "edge_shift")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"PartConfig.{name} must be positive, got {getattr(self, name)}")
        for name in ("k_features", "k_graph", "n_components", "max_iter", "max_clusters"):
            if getattr(self, name) < 1:
                raise ValueError(f"PartConfig.{name} must be at least 1")
        if not 0.0 <= self.majority < 1.0 or not 0.0 <= self.min_share <= 1.0:
            raise ValueError("PartConfig.majority must lie in [0, 1), min_share in [0, 1]")
        if self.potts_normal_dot is not None and not -1.0 <= self.potts_normal_dot <= 1.0:
            raise ValueError("PartConfig.potts_normal_dot must lie in [-1, 1] or be None, got "
                             f"{self.potts_normal_dot}")
        if self.refit not in REFITS:
            raise ValueError(f"PartConfig.refit must be one of {REFITS}, got {self.refit!r}")
        if self.nan_policy not in ("raise", "drop"):
            raise ValueError(f"unknown nan_policy {self.nan_policy!r}")


@dataclass(frozen=True)
class PartEstimate:
    """One GrabCut estimate of an object's part, from one frame and one other object."""

    frame: int  # index into the demo's time steps
    time: float
    other: str  # the object it interacted with
    seed: np.ndarray  # (P,) bool, the interacting points
    mask: np.ndarray  # (P,) bool, the GrabCut foreground
    n_iter: int
    converged: bool
    cluster: int = -1  # the cluster it fell in (-1 before clustering)


@dataclass(frozen=True)
class PartSet:
    """The parts of one object in one demonstration (K parts, P points)."""

    name: str
    points: np.ndarray  # (P, 3) the object's cloud, object frame (as given)
    normals: np.ndarray  # (P, 3) unit normals (zero on invalid rows)
    masks: np.ndarray  # (K, P) bool; disjoint from extraction, may overlap after matching fills
    means: np.ndarray  # (K, 6) mean [position, normal], object frame
    covs: np.ndarray  # (K, 6, 6) covariance, regularised by the paper's hyperparameters
    rest_mask: np.ndarray  # (P,) bool, valid points in no part
    rest_mean: np.ndarray | None  # (6,), None when the rest is empty
    rest_cov: np.ndarray | None  # (6, 6)
    valid: np.ndarray  # (P,) bool, rows that were finite (all True unless nan_policy="drop")
    interacted: bool  # some estimate was made for this object
    interacting: np.ndarray  # (P,) bool, every point that was a seed in some kept frame
    interacts_with: tuple[str, ...] = ()
    support: np.ndarray | None = None  # (K,) int, estimates behind each part (oracle: 0)
    source: np.ndarray | None = None  # (K,) int, part index before matching (-1 = the rest)
    filled: np.ndarray | None = None  # (K,) bool, filled in by the matching
    gt_ids: np.ndarray | None = None  # (K,) int, oracle modes: the gt label of each part
    estimates: tuple[PartEstimate, ...] = ()
    mode: str = "grabcut"
    n_clusters_scores: Mapping[int, float] = field(default_factory=dict)
    sigmas: tuple[float, float] = (0.025, 0.25)  # the Gaussians' (position, normal) additions
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        k = self.masks.shape[0]
        for name in ("support", "source", "filled"):
            if getattr(self, name) is None:
                default = {"support": np.zeros(k, np.int64), "source": np.arange(k),
                           "filled": np.zeros(k, bool)}[name]
                object.__setattr__(self, name, default)

    @property
    def n_points(self) -> int:
        return int(self.masks.shape[1])

    @property
    def n_parts(self) -> int:
        """Number of (affordance-bearing) parts, the rest not counted."""
        return int(self.masks.shape[0])

    @property
    def labels(self) -> np.ndarray:
        """(P,) int: the part of each point, -1 = no part; the lowest index where parts overlap."""
        lab = np.full(self.n_points, -1, np.int64)
        for k in range(self.n_parts - 1, -1, -1):
            lab[self.masks[k]] = k
        return lab

    @property
    def labels_with_rest(self) -> np.ndarray:
        """(P,) int: `labels` with the rest numbered ``n_parts`` (invalid rows stay -1)."""
        lab = self.labels
        lab[(lab < 0) & self.valid] = self.n_parts
        return lab


@dataclass
class MatchReport:
    """What `match_parts` found and did (D demos, M object slots)."""

    slots: list[str]  # object slot names (the prototype demo's keys, or its order)
    counts: np.ndarray  # (D, M) int, parts per object instance before matching
    mode: dict[str, int]  # per slot, the mode number of parts
    prototype: dict[str, int]  # per slot, the prototype demo's index
    frac_mode: float  # share of object instances with the mode number of parts
    frac_more: float
    frac_fewer: float
    dropped: list[tuple[int, str, int]] = field(default_factory=list)  # (demo, slot, part)
    filled: list[tuple[int, str, int, int]] = field(default_factory=list)
    # (demo, slot, prototype part, source part or -1 for the rest)
    without_parts: list[tuple[int, str]] = field(default_factory=list)  # never interacted
    notes: list[str] = field(default_factory=list)

    @property
    def n_instances(self) -> int:
        return int(self.counts.size)

    def summary(self) -> str:
        return (f"{self.n_instances} object instances: {100 * self.frac_mode:.1f}% with the mode "
                f"number of parts, {100 * self.frac_more:.1f}% more, "
                f"{100 * self.frac_fewer:.1f}% fewer; {len(self.dropped)} parts dropped, "
                f"{len(self.filled)} filled, {len(self.without_parts)} instances without parts")


# --------------------------------------------------------------------------------------------
# Gaussians and the Bhattacharyya kernel


def fit_part_gaussian(points: np.ndarray, normals: np.ndarray, mask: np.ndarray | None = None,
                      position_sigma: float = 0.025,
                      normal_sigma: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Mean (6,) and covariance (6, 6) of [position, normal] over the masked points.

    The maximum-likelihood covariance plus diag(position_sigma^2 x3, normal_sigma^2 x3): the
    paper's "additional covariance hyperparameters", read as standard deviations.
    """
    x = np.concatenate([np.asarray(points, np.float64), np.asarray(normals, np.float64)], axis=1)
    if mask is not None:
        x = x[np.asarray(mask, bool)]
    if x.shape[0] == 0:
        raise ValueError("cannot fit a Gaussian to an empty part")
    mean = x.mean(axis=0)
    d = x - mean
    cov = d.T @ d / x.shape[0]
    cov += np.diag([position_sigma**2] * 3 + [normal_sigma**2] * 3)
    return mean, cov


def bhattacharyya_matrix(means_a: np.ndarray, covs_a: np.ndarray, means_b: np.ndarray,
                         covs_b: np.ndarray) -> np.ndarray:
    """Bhattacharyya kernel ``int sqrt(p q) = exp(-D_B)`` between Gaussians: (A, B) in [0, 1].

    ``D_B = 1/8 d^T S^-1 d + 1/2 ln(det S / sqrt(det S1 det S2))``, ``S = (S1 + S2) / 2``,
    ``d = m1 - m2`` (Jebara & Kondor 2003's probability product kernel with rho = 1/2).
    means (A, d) / (B, d), covs (A, d, d) / (B, d, d), positive definite.
    """
    ma, ca = np.asarray(means_a, np.float64), np.asarray(covs_a, np.float64)
    mb, cb = np.asarray(means_b, np.float64), np.asarray(covs_b, np.float64)
    if ma.shape[0] == 0 or mb.shape[0] == 0:
        return np.zeros((ma.shape[0], mb.shape[0]))
    s = 0.5 * (ca[:, None] + cb[None, :])  # (A, B, d, d)
    diff = ma[:, None] - mb[None, :]  # (A, B, d)
    sol = np.linalg.solve(s, diff[..., None])[..., 0]
    maha = np.einsum("abi,abi->ab", diff, sol)
    _, ld = np.linalg.slogdet(s)
    _, lda = np.linalg.slogdet(ca)
    _, ldb = np.linalg.slogdet(cb)
    dist = maha / 8.0 + 0.5 * (ld - 0.5 * (lda[:, None] + ldb[None, :]))
    return np.exp(-np.maximum(dist, 0.0))


def bhattacharyya(mean1: np.ndarray, cov1: np.ndarray, mean2: np.ndarray,
                  cov2: np.ndarray) -> float:
    """Bhattacharyya kernel between two Gaussians (see `bhattacharyya_matrix`)."""
    m1, m2 = np.atleast_1d(mean1), np.atleast_1d(mean2)
    c1 = np.asarray(cov1, np.float64).reshape(m1.size, m1.size)
    c2 = np.asarray(cov2, np.float64).reshape(m2.size, m2.size)
    return float(bhattacharyya_matrix(m1[None], c1[None], m2[None], c2[None])[0, 0])


# --------------------------------------------------------------------------------------------
# Poses, frames, interactions


def subsample_frames(time: np.ndarray, rate_hz: float = 1.0,
                     include_last: bool = True) -> np.ndarray:
    """Indices of the samples kept at ``rate_hz``: the first at or after t0 + n / rate_hz.

    time (T,) non-decreasing. With ``include_last`` the last sample is kept as well.
    """
    t = np.asarray(time, np.float64)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"time must be a non-empty 1-D array, got shape {t.shape}")
    if rate_hz <= 0:
        raise ValueError("rate_hz must be positive")
    targets = np.arange(t[0], t[-1] + 1e-9, 1.0 / rate_hz)
    idx = np.searchsorted(t, targets - 1e-9, side="left")
    idx = idx[idx < t.size]
    if include_last:
        idx = np.append(idx, t.size - 1)
    return np.unique(idx)


def interacting_points(points_a: np.ndarray, normals_a: np.ndarray, points_b: np.ndarray,
                       normals_b: np.ndarray, distance: float = 0.02,
                       normal_dot: float = -0.5, tree_b: cKDTree | None = None,
                       edges_a: np.ndarray | None = None,
                       edges_b: np.ndarray | None = None) -> np.ndarray:
    """(Pa,) bool: points of A within ``distance`` of a point of B with normals' dot < normal_dot.

    All arrays in one common frame (``base_link``); normals unit. ``edges_a`` / ``edges_b``
    (P, 3): a second normal per point, the outward edge direction of a thin structure
    (`skillprior.perception.local_features.edge_normals`; zero rows: none). A point on such an edge
    lies
    on two faces of the extruded shape, so a pair opposes when any of its normals do.
    """
    return _interacting_pair(points_a, normals_a, points_b, normals_b, distance, normal_dot,
                             tree_b=tree_b, edges_a=edges_a, edges_b=edges_b)[0]


def _interacting_pair(points_a: np.ndarray, normals_a: np.ndarray, points_b: np.ndarray,
                      normals_b: np.ndarray, distance: float, normal_dot: float,
                      tree_a: cKDTree | None = None, tree_b: cKDTree | None = None,
                      edges_a: np.ndarray | None = None, edges_b: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The interacting points of A with B (Pa,) and of B with A (Pb,), from one pair search
    (the relation is symmetric; see `interacting_points`)."""
    pa, pb = np.asarray(points_a, np.float64), np.asarray(points_b, np.float64)
    out_a, out_b = np.zeros(pa.shape[0], bool), np.zeros(pb.shape[0], bool)
    if pa.shape[0] == 0 or pb.shape[0] == 0:
        return out_a, out_b
    lo_a, hi_a = pa.min(0), pa.max(0)
    lo_b, hi_b = pb.min(0), pb.max(0)
    if np.any(lo_a - hi_b > distance) or np.any(lo_b - hi_a > distance):
        return out_a, out_b
    ta = tree_a if tree_a is not None else cKDTree(pa)
    tb = tree_b if tree_b is not None else cKDTree(pb)
    pairs = ta.sparse_distance_matrix(tb, distance, output_type="ndarray")
    if pairs.size == 0:
        return out_a, out_b
    i, j = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    na, nb = np.asarray(normals_a, np.float64), np.asarray(normals_b, np.float64)
    # a pair opposes when any of its normal combinations' inner products lies below normal_dot
    # (the smallest of them does); a zero row is no normal and never opposes. Each combination is
    # tested on the pairs where both its rows are real: all of them for the model normals, those
    # holding an edge point for an edge normal (few)
    side_a = [na] if edges_a is None else [na, np.asarray(edges_a, np.float64)]
    side_b = [nb] if edges_b is None else [nb, np.asarray(edges_b, np.float64)]
    real_a = [np.abs(u) @ np.ones(3) != 0 for u in side_a]  # (Pa,) per normal kind
    real_b = [np.abs(v) @ np.ones(3) != 0 for v in side_b]
    opposing = np.zeros(i.size, bool)
    for u, ru in zip(side_a, real_a, strict=True):
        for v, rv in zip(side_b, real_b, strict=True):
            if ru.all() and rv.all():
                opposing |= np.einsum("ni,ni->n", u[i], v[j]) < normal_dot
                continue
            k = np.flatnonzero(ru[i] & rv[j])
            if k.size:
                opposing[k] |= np.einsum("ni,ni->n", u[i[k]], v[j[k]]) < normal_dot
    out_a[i[opposing]] = True
    out_b[j[opposing]] = True
    return out_a, out_b


# --------------------------------------------------------------------------------------------
# Clustering of the per-frame estimates


def _cluster_score(kernel: np.ndarray, assign: np.ndarray) -> float:
    """The paper's criterion of a clustering: the mean intra-cluster minus the mean
    inter-cluster kernel value. kernel (n, n) symmetric with unit diagonal, assign (n,) int.

    The intra-cluster values are the entries of the clusters' diagonal blocks of the kernel
    matrix, each estimate's value with itself (1) included; the inter-cluster values are the
    entries outside those blocks (none for one cluster: 0 is subtracted). One rule for every
    number of clusters: a singleton cluster's only intra value is its own 1. (Until
    2026-12-15 the diagonal was left out except when every cluster was a singleton, where the
    intra mean was set to 1: that one clustering was scored by another rule.) Means, not sums:
    with sums, intra minus inter is the sum of all values minus twice the inter sum, largest
    for one cluster whatever the kernel, so no number of clusters would ever be chosen.
    """
    same = assign[:, None] == assign[None, :]
    intra = float(kernel[same].mean())  # never empty: the diagonal
    inter = float(kernel[~same].mean()) if (~same).any() else 0.0
    return intra - inter


def cluster_estimates(masks: np.ndarray, points: np.ndarray, normals: np.ndarray,
                      config: PartConfig = PartConfig()) -> tuple[
                          np.ndarray, np.ndarray, np.ndarray, dict[int, float]]:
    """Merge n part estimates (n, P) bool into K parts.

    Returns (parts (K, P) bool, support (K,) int, assignment (n,) int of each estimate to its
    part or -1 when its cluster left an empty part, scores {n_clusters: score}). Parts are ordered
    by support, then size, both descending; a point in the majority of several clusters goes to
    the one where its share is largest.
    """
    m = np.asarray(masks, bool)
    n = m.shape[0]
    if n == 0:
        return np.zeros((0, m.shape[1]), bool), np.zeros(0, np.int64), np.zeros(0, np.int64), {}
    gauss = [fit_part_gaussian(points, normals, mk, config.position_sigma, config.normal_sigma)
             for mk in m]
    means = np.stack([g[0] for g in gauss])
    covs = np.stack([g[1] for g in gauss])
    kernel = bhattacharyya_matrix(means, covs, means, covs)
    kernel = 0.5 * (kernel + kernel.T)
    np.fill_diagonal(kernel, 1.0)

    scores: dict[int, float] = {}
    best_assign, best_score = np.zeros(n, np.int64), -np.inf
    for k in range(1, min(config.max_clusters, n) + 1):
        if k == 1:
            assign = np.zeros(n, np.int64)
        elif k == n:
            assign = np.arange(n)
        else:
            sc = SpectralClustering(n_clusters=k, affinity="precomputed",
                                    random_state=config.random_state)
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*not fully connected.*")
                assign = sc.fit_predict(kernel + 1e-12).astype(np.int64)
        s = _cluster_score(kernel, assign)
        scores[k] = s
        if s > best_score + 1e-9:
            best_score, best_assign = s, assign

    labels = np.unique(best_assign)
    share = np.stack([m[best_assign == c].mean(axis=0) for c in labels])  # (C, P)
    support = np.array([np.sum(best_assign == c) for c in labels])
    member = share > config.majority
    winner = np.argmax(np.where(member, share, -1.0), axis=0)
    parts = np.zeros_like(member)
    has = member.any(axis=0)
    parts[winner[has], np.nonzero(has)[0]] = True
    keep = parts.any(axis=1)
    order = sorted(np.nonzero(keep)[0], key=lambda c: (-support[c], -parts[c].sum(), c))
    relabel = {int(labels[c]): i for i, c in enumerate(order)}
    assignment = np.array([relabel.get(int(a), -1) for a in best_assign], np.int64)
    return parts[order], support[order].astype(np.int64), assignment, scores


# --------------------------------------------------------------------------------------------
# Extraction


def _field(obj: Any, name: str, required: bool = True) -> Any:
    if isinstance(obj, Mapping):
        if name in obj:
            return obj[name]
    elif hasattr(obj, name):
        return getattr(obj, name)
    if required:
        raise ValueError(f"object is missing the field {name!r}")
    return None


@dataclass
class _Obj:
    name: str
    points: np.ndarray  # (P, 3) all rows
    normals: np.ndarray  # (P, 3) unit (invalid rows zero)
    valid: np.ndarray  # (P,) bool
    rot: np.ndarray  # (T, 3, 3)
    trans: np.ndarray  # (T, 3)
    gt: np.ndarray | None
    notes: list[str]


def _prepare(name: str, obj: Any, time: np.ndarray, cfg: PartConfig) -> _Obj:
    pts = np.asarray(_field(obj, "points"), np.float64)
    nrm = np.asarray(_field(obj, "normals"), np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"{name}: points must have shape (P, 3), got {pts.shape}")
    if nrm.shape != pts.shape:
        raise ValueError(f"{name}: normals must have shape {pts.shape}, got {nrm.shape}")
    if pts.shape[0] == 0:
        raise ValueError(f"{name}: the point cloud is empty")
    notes: list[str] = []
    valid = np.all(np.isfinite(pts), axis=1) & np.all(np.isfinite(nrm), axis=1)
    length = np.where(valid, np.linalg.norm(np.where(valid[:, None], nrm, 0.0), axis=1), 0.0)
    zero = valid & (length <= 1e-12)
    if zero.any():
        raise ValueError(f"{name}: {int(zero.sum())} normals have zero length")
    if not valid.all():
        msg = f"{name}: {int((~valid).sum())} of {valid.size} rows have non-finite values"
        if cfg.nan_policy == "raise":
            raise ValueError(msg + " (PartConfig.nan_policy='drop' leaves them out)")
        _warn(msg + "; they are left out and flagged in PartSet.valid")
        notes.append(msg + "; left out")
    if valid.sum() < MIN_POINTS:
        raise ValueError(f"{name}: a cloud needs at least {MIN_POINTS} valid points, "
                         f"got {int(valid.sum())}")
    nrm = np.where(valid[:, None], nrm, 0.0) / np.where(length > 0, length, 1.0)[:, None]
    pose = np.asarray(_field(obj, "pose"), np.float64)
    if pose.ndim != 2 or pose.shape[1] != 7:
        raise ValueError(f"{name}: pose must have shape (T, 7), got {pose.shape}")
    if pose.shape[0] != time.size:
        raise ValueError(f"{name}: pose has {pose.shape[0]} steps but time has {time.size}")
    if not np.all(np.isfinite(pose)):
        raise ValueError(f"{name}: pose has non-finite values")
    rot = quat_to_matrix(pose[:, 3:])
    gt = _field(obj, "gt_part", required=False)
    if gt is not None:
        gt = np.asarray(gt)
        if gt.shape != (pts.shape[0],):
            raise ValueError(f"{name}: gt_part must have shape ({pts.shape[0]},), got {gt.shape}")
        gt = gt.astype(np.int64)
    return _Obj(name, pts, nrm, valid, rot, pose[:, :3], gt, notes)


def _demo_time(demo_objects: Mapping[str, Any], time: np.ndarray | None) -> np.ndarray:
    if time is None:
        times = [np.asarray(_field(o, "time"), np.float64) for o in demo_objects.values()]
        t = times[0]
        for name, other in zip(demo_objects, times, strict=True):
            if other.shape != t.shape or not np.allclose(other, t):
                raise ValueError(f"{name}: its time stamps differ from the first object's; "
                                 "pass a common `time`")
    else:
        t = np.asarray(time, np.float64)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"time must be a non-empty 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise ValueError("time must be finite and non-decreasing")
    return t


def interacting_gt_parts(gt_part: np.ndarray, interacting: np.ndarray | Iterable[int] | None,
                         min_share: float = 0.1) -> np.ndarray:
    """The gt part ids that interact (sorted).

    ``interacting`` is a (P,) bool mask of interacting points (a gt part interacts when it holds
    at least ``min_share`` of them, so that a few seed points spilling over an edge do not count),
    a sequence of gt ids (returned as given), or None (every gt id >= 0).
    """
    gt = np.asarray(gt_part, np.int64)
    if interacting is None:
        return np.unique(gt[gt >= 0])
    arr = np.asarray(list(interacting) if not isinstance(interacting, np.ndarray)
                     else interacting)
    if arr.dtype == bool:
        if arr.shape != gt.shape:
            raise ValueError(f"interacting mask must have shape {gt.shape}, got {arr.shape}")
        hits = gt[arr & (gt >= 0)]
        if hits.size == 0:
            return np.zeros(0, np.int64)
        ids, counts = np.unique(hits, return_counts=True)
        return ids[counts >= min_share * hits.size]
    return np.unique(arr.astype(np.int64))


def _part_set(o: _Obj, masks: np.ndarray, cfg: PartConfig, **kw: Any) -> PartSet:
    pts, nrm = o.points, o.normals
    masks = masks & o.valid[None]
    gauss = [fit_part_gaussian(pts, nrm, mk, cfg.position_sigma, cfg.normal_sigma)
             for mk in masks]
    means = np.stack([g[0] for g in gauss]) if gauss else np.zeros((0, 6))
    covs = np.stack([g[1] for g in gauss]) if gauss else np.zeros((0, 6, 6))
    rest = o.valid & ~masks.any(axis=0)
    rest_mean, rest_cov = (fit_part_gaussian(pts, nrm, rest, cfg.position_sigma,
                                             cfg.normal_sigma) if rest.any() else (None, None))
    return PartSet(name=o.name, points=pts, normals=nrm, masks=masks, means=means, covs=covs,
                   rest_mask=rest, rest_mean=rest_mean, rest_cov=rest_cov, valid=o.valid.copy(),
                   sigmas=(cfg.position_sigma, cfg.normal_sigma), **kw)


def _environment(environment: Mapping[str, Any] | None, names: Sequence[str]
                 ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """name -> (points (Q, 3), unit normals (Q, 3)) of the static clouds, checked."""
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if environment is None:
        return out
    if not isinstance(environment, Mapping):
        raise ValueError("environment must be a mapping name -> static cloud (points, normals)")
    for name, e in environment.items():
        name = str(name)
        if name in names:
            raise ValueError(f"environment {name!r} has the name of an object")
        pts = np.asarray(_field(e, "points"), np.float64)
        nrm = np.asarray(_field(e, "normals"), np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or nrm.shape != pts.shape:
            raise ValueError(f"environment {name!r}: points and normals must have one shape "
                             f"(Q, 3), got {pts.shape} and {nrm.shape}")
        if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(nrm))):
            raise ValueError(f"environment {name!r} has non-finite points or normals")
        length = np.linalg.norm(nrm, axis=1)
        if np.any(length <= 1e-12):
            raise ValueError(f"environment {name!r}: {int(np.sum(length <= 1e-12))} normals "
                             "have zero length")
        out[name] = (pts, nrm / length[:, None])
    return out


def extract_parts(demo_objects: Mapping[str, Any], time: np.ndarray | None = None, *,
                  config: PartConfig = PartConfig(),
                  mode: Literal["grabcut", "oracle", "oracle_interacting"] = "grabcut",
                  environment: Mapping[str, Any] | None = None,
                  ) -> dict[str, PartSet]:
    """The parts of every object of one demonstration (see the module docstring).

    ``environment``: static interaction partners that get no parts themselves (the table), name
    -> mapping or object with ``points`` (Q, 3) and ``normals`` (Q, 3) in ``base_link``
    (`skillprior.perception.environment.environment_clouds` builds them from a task file).
    """
    cfg = config
    if mode not in ("grabcut", "oracle", "oracle_interacting"):
        raise ValueError(f"unknown mode {mode!r}")
    if not isinstance(demo_objects, Mapping) or len(demo_objects) == 0:
        raise ValueError("demo_objects must be a non-empty mapping name -> object arrays")
    t = _demo_time(demo_objects, time)
    objs = {name: _prepare(str(name), o, t, cfg) for name, o in demo_objects.items()}
    if mode != "grabcut":
        missing = [n for n, o in objs.items() if o.gt is None]
        if missing:
            raise ValueError(f"mode={mode!r} needs gt_part for {missing}")
    names = list(objs)
    env = _environment(environment, names)
    if len(names) < 2 and not env:
        _warn(f"demo has a single object ({names[0]}): nothing can interact")
    edges = {n: (edge_normals(o.points[o.valid], cfg.edge_radius, cfg.edge_thickness,
                              cfg.edge_shift) if cfg.edge_normals else None)
             for n, o in objs.items()}

    frames = subsample_frames(t, cfg.rate_hz, cfg.include_last_frame)

    def world(f: int) -> dict[str, tuple]:
        out = {}
        for n, o in objs.items():
            idx = np.nonzero(o.valid)[0]
            p = o.points[idx] @ o.rot[f].T + o.trans[f]
            nn = o.normals[idx] @ o.rot[f].T
            ee = None if edges[n] is None else edges[n] @ o.rot[f].T
            out[n] = (idx, p, nn, cKDTree(p), ee)
        return out

    scenes = {int(f): world(int(f)) for f in frames}
    env_trees: dict[str, tuple[np.ndarray, np.ndarray, cKDTree]] = {}
    if env:  # only the environment near the objects matters: crop it to their reach
        lo = np.min([w[n][1].min(0) for w in scenes.values() for n in names], axis=0)
        hi = np.max([w[n][1].max(0) for w in scenes.values() for n in names], axis=0)
        for e, (pe, ne) in env.items():
            near = np.all((pe >= lo - cfg.distance) & (pe <= hi + cfg.distance), axis=1)
            if near.any():
                env_trees[e] = (pe[near], ne[near], cKDTree(pe[near]))
    resting: dict[tuple[str, str], np.ndarray] = {}
    if env_trees and cfg.ignore_resting_contact:
        first = scenes[0] if 0 in scenes else world(0)
        for a in names:
            ia, pa, na, _, ea = first[a]
            for e, (pe, ne, te) in env_trees.items():
                resting[a, e] = interacting_points(pa, na, pe, ne, cfg.distance, cfg.normal_dot,
                                                   tree_b=te, edges_a=ea)

    seeds: dict[str, list[tuple[int, str, np.ndarray]]] = {n: [] for n in names}
    for f in frames:
        scene = scenes[int(f)]
        hits: dict[tuple[str, str], np.ndarray] = {}  # (a, partner) -> (Pa,) bool
        for ai, a in enumerate(names):
            _, pa, na, ta, ea = scene[a]
            for b in names[ai + 1:]:  # one search per unordered pair of objects
                _, pb, nb, tb, eb = scene[b]
                hits[a, b], hits[b, a] = _interacting_pair(
                    pa, na, pb, nb, cfg.distance, cfg.normal_dot, tree_a=ta, tree_b=tb,
                    edges_a=ea, edges_b=eb)
            for e, (pe, ne, te) in env_trees.items():
                hits[a, e] = _interacting_pair(pa, na, pe, ne, cfg.distance, cfg.normal_dot,
                                               tree_a=ta, tree_b=te, edges_a=ea)[0]
        for a in names:
            ia = scene[a][0]
            for b in [b for b in names if b != a] + list(env_trees):
                hit = hits[a, b]
                if (a, b) in resting:
                    hit = hit & ~resting[a, b]
                if hit.sum() >= max(cfg.min_interacting, 1):
                    full = np.zeros(objs[a].points.shape[0], bool)
                    full[ia[hit]] = True
                    seeds[a].append((int(f), b, full))

    out: dict[str, PartSet] = {}
    for n, o in objs.items():
        interacting = np.zeros(o.points.shape[0], bool)
        for _, _, s in seeds[n]:
            interacting |= s
        partners = tuple(sorted({b for _, b, _ in seeds[n]}))
        notes = list(o.notes)
        if not seeds[n]:
            msg = (f"{n}: never interacts with another object or the environment (no point "
                   f"within {cfg.distance} m with opposing normals in {frames.size} frames); "
                   "no parts")
            _warn(msg)
            notes.append(msg)
        if mode != "grabcut":
            gt = o.gt
            ids = np.unique(gt[(gt >= 0) & o.valid])
            if mode == "oracle_interacting":
                ids = interacting_gt_parts(gt, interacting & o.valid, cfg.min_share)
            masks = (gt[None] == ids[:, None]) if ids.size else np.zeros((0, gt.size), bool)
            out[n] = _part_set(o, masks, cfg, interacted=bool(seeds[n]), interacting=interacting,
                               interacts_with=partners, gt_ids=ids, mode=mode, notes=tuple(notes))
            continue
        if not seeds[n]:
            out[n] = _part_set(o, np.zeros((0, o.points.shape[0]), bool), cfg, interacted=False,
                               interacting=interacting, interacts_with=(), mode=mode,
                               notes=tuple(notes))
            continue
        out[n] = _grabcut_parts(o, seeds[n], t, cfg, interacting, partners, notes)
    return out


def _grabcut_parts(o: _Obj, seeds: list[tuple[int, str, np.ndarray]], t: np.ndarray,
                   cfg: PartConfig, interacting: np.ndarray, partners: tuple[str, ...],
                   notes: list[str]) -> PartSet:
    idx = np.nonzero(o.valid)[0]
    pts, nrm = o.points[idx], o.normals[idx]
    pf = point_features(pts, nrm, k=cfg.k_features)
    X = grabcut_features(pf, resolution={"position": cfg.position_resolution})
    edges = knn_graph(pts, k=cfg.k_graph)
    if cfg.potts_normal_dot is not None:
        edges = potts_edges(edges, nrm, cfg.potts_normal_dot)
    cache: dict[bytes, tuple[np.ndarray, int, bool]] = {}
    unaries = UnaryCache(X)  # shared by the runs from this object's seeds
    estimates: list[PartEstimate] = []
    for f, b, seed_full in seeds:
        seed = seed_full[idx]
        key = np.packbits(seed).tobytes()
        if key not in cache:
            r = grabcut(X, edges, seed, n_components=cfg.n_components, pairwise=cfg.pairwise,
                        max_iter=cfg.max_iter, hard_seed=cfg.hard_seed,
                        min_weight=cfg.min_weight, class_weights=cfg.class_weights,
                        random_state=cfg.random_state, cache=unaries, refit=cfg.refit)
            if r.degenerate:
                notes.append(f"{o.name}: GrabCut at frame {f} (with {b}) took the whole cloud")
            cache[key] = (r.labels, r.n_iter, r.converged)
        lab, n_iter, conv = cache[key]
        mask = np.zeros(o.points.shape[0], bool)
        mask[idx[lab]] = True
        estimates.append(PartEstimate(frame=f, time=float(t[f]), other=b, seed=seed_full,
                                      mask=mask, n_iter=n_iter, converged=conv))
    masks = np.stack([e.mask for e in estimates])
    parts, support, assign, scores = cluster_estimates(masks[:, idx], pts, nrm, cfg)
    if np.any(assign < 0):
        notes.append(f"{o.name}: {int(np.sum(assign < 0))} estimates fell in clusters whose "
                     "majority part was empty")
    full = np.zeros((parts.shape[0], o.points.shape[0]), bool)
    full[:, idx] = parts
    estimates = [dataclasses.replace(e, cluster=int(a)) for e, a in zip(estimates, assign,
                                                                        strict=True)]
    return _part_set(o, full, cfg, interacted=True, interacting=interacting,
                     interacts_with=partners, support=support, estimates=tuple(estimates),
                     mode="grabcut", n_clusters_scores=scores, notes=tuple(notes))


# --------------------------------------------------------------------------------------------
# Matching across demonstrations


def _slots(demos: Sequence[Mapping[str, PartSet]], by: str) -> list[list[str]]:
    """Per demo, its object keys in slot order."""
    n_obj = [len(d) for d in demos]
    if len(set(n_obj)) > 1:
        raise ValueError(f"demos have different numbers of objects: {n_obj}")
    if by == "key":
        ref = list(demos[0])
        for i, d in enumerate(demos):
            if set(d) != set(ref):
                raise ValueError(f"demo {i} has objects {sorted(d)} but demo 0 has {sorted(ref)}"
                                 " (use by='order' to pair objects by position)")
        return [ref for _ in demos]
    if by == "order":
        return [list(d) for d in demos]
    raise ValueError(f"unknown by={by!r}; use 'key' or 'order'")


def _mode(counts: np.ndarray) -> int:
    c = Counter(int(x) for x in counts)
    top = max(c.values())
    return min(k for k, v in c.items() if v == top)


def reorder_parts(ps: PartSet, choice: Sequence[int],
                  filled: Sequence[bool] | None = None) -> PartSet:
    """A PartSet whose part i is ps's part ``choice[i]`` (-1 = its rest).

    Parts may repeat or be left out; the rest (and its Gaussian) is recomputed as the valid points
    in none of the chosen parts. ``source`` maps back to ps's original numbering.
    """
    choice = [int(c) for c in choice]
    if filled is None:
        filled = [False] * len(choice)
    if any(c >= ps.n_parts or c < -1 for c in choice):
        raise ValueError(f"part indices must lie in [-1, {ps.n_parts}), got {choice}")
    if -1 in choice and ps.rest_mean is None:
        raise ValueError(f"{ps.name}: the rest is empty and cannot be chosen")
    masks, means, covs, support = [], [], [], []
    for c in choice:
        if c >= 0:
            masks.append(ps.masks[c])
            means.append(ps.means[c])
            covs.append(ps.covs[c])
            support.append(int(ps.support[c]))
        else:
            masks.append(ps.rest_mask)
            means.append(ps.rest_mean)
            covs.append(ps.rest_cov)
            support.append(0)
    k = len(choice)
    masks_a = np.stack(masks) if k else np.zeros((0, ps.n_points), bool)
    rest = ps.valid & ~masks_a.any(axis=0)
    rest_mean, rest_cov = (fit_part_gaussian(ps.points, ps.normals, rest, *ps.sigmas)
                           if rest.any() else (None, None))
    gt_ids = None
    if ps.gt_ids is not None:
        gt_ids = np.array([ps.gt_ids[c] if c >= 0 else -1 for c in choice], np.int64)
    return dataclasses.replace(
        ps, masks=masks_a, means=np.stack(means) if k else np.zeros((0, 6)),
        covs=np.stack(covs) if k else np.zeros((0, 6, 6)), rest_mask=rest, rest_mean=rest_mean,
        rest_cov=rest_cov, support=np.array(support, np.int64),
        source=np.array([int(ps.source[c]) if c >= 0 else -1 for c in choice], np.int64),
        filled=np.array(filled, bool), gt_ids=gt_ids)


def match_parts(demos: Sequence[Mapping[str, PartSet]], by: Literal["key", "order"] = "key"
                ) -> tuple[list[dict[str, PartSet]], MatchReport]:
    """Make the parts of the demos of one task consistent with a prototype demo.

    Returns the matched part sets (same keys as the input, part i of a slot corresponding to the
    prototype's part i in every demo) and a `MatchReport`.
    """
    if len(demos) == 0:
        raise ValueError("match_parts needs at least one demo")
    keys = _slots(demos, by)
    n_demo, n_slot = len(demos), len(keys[0])
    slot_names = list(keys[0])
    counts = np.array([[demos[d][keys[d][s]].n_parts for s in range(n_slot)]
                       for d in range(n_demo)], np.int64).reshape(n_demo, n_slot)
    modes = [_mode(counts[:, s]) for s in range(n_slot)] if n_demo else []
    at_mode = counts == np.array(modes)[None]
    main = int(np.argmax(at_mode.sum(axis=1)))
    protos = [main if at_mode[main, s] else int(np.argmax(at_mode[:, s])) for s in range(n_slot)]
    mode_arr = np.array(modes)[None]
    report = MatchReport(
        slots=slot_names, counts=counts, mode=dict(zip(slot_names, modes, strict=True)),
        prototype=dict(zip(slot_names, protos, strict=True)),
        frac_mode=float(np.mean(counts == mode_arr)), frac_more=float(np.mean(counts > mode_arr)),
        frac_fewer=float(np.mean(counts < mode_arr)))

    out: list[dict[str, PartSet]] = [dict() for _ in range(n_demo)]
    for s, slot in enumerate(slot_names):
        proto = demos[protos[s]][keys[protos[s]][s]]
        kp = proto.n_parts
        for d in range(n_demo):
            key = keys[d][s]
            ps = demos[d][key]
            if not ps.interacted:
                report.without_parts.append((d, slot))
            if d == protos[s]:
                out[d][key] = reorder_parts(ps, list(range(kp)), [False] * kp)
                continue
            sim = bhattacharyya_matrix(proto.means, proto.covs, ps.means, ps.covs)  # (kp, kd)
            choice = [-2] * kp
            rows, cols = linear_sum_assignment(sim, maximize=True) if sim.size else ([], [])
            for r, c in zip(rows, cols, strict=True):
                choice[int(r)] = int(c)
            used = set(int(c) for c in cols)
            for c in range(ps.n_parts):
                if c not in used:
                    report.dropped.append((d, slot, c))
            filled = [False] * kp
            for r in range(kp):
                if choice[r] != -2:
                    continue
                cand_m = [ps.means[c] for c in range(ps.n_parts)]
                cand_c = [ps.covs[c] for c in range(ps.n_parts)]
                ids = list(range(ps.n_parts))
                if ps.rest_mean is not None:
                    cand_m.append(ps.rest_mean)
                    cand_c.append(ps.rest_cov)
                    ids.append(-1)
                if not ids:
                    raise ValueError(f"demo {d}, {key}: no part and no rest to fill part {r}")
                k = bhattacharyya_matrix(proto.means[r:r + 1], proto.covs[r:r + 1],
                                         np.stack(cand_m), np.stack(cand_c))[0]
                choice[r] = ids[int(np.argmax(k))]
                filled[r] = True
                report.filled.append((d, slot, r, choice[r]))
            out[d][key] = reorder_parts(ps, choice, filled)
    for d, slot in report.without_parts:
        report.notes.append(f"demo {d}: {slot} never interacted and has no parts")
    if report.dropped or report.filled:
        log.info("match_parts: %s", report.summary())
    return out, report


# --------------------------------------------------------------------------------------------
# Evaluation


def per_part_iou(labels: np.ndarray, gt_part: np.ndarray,
                 interacting: np.ndarray | Iterable[int] | None = None,
                 min_share: float = 0.1) -> dict[int, float]:
    """{gt id: best IoU of that gt part with any predicted part} over the interacting gt parts.

    labels (P,) int (-1 = no part) or masks (K, P) bool; gt_part (P,) int; ``interacting`` as in
    `interacting_gt_parts`.
    """
    gt = np.asarray(gt_part, np.int64)
    lab = np.asarray(labels)
    if lab.ndim == 2:
        masks = lab.astype(bool)
    else:
        if lab.shape != gt.shape:
            raise ValueError(f"labels must have shape {gt.shape}, got {lab.shape}")
        ids = np.unique(lab[lab >= 0])
        masks = lab[None] == ids[:, None] if ids.size else np.zeros((0, gt.size), bool)
    if masks.shape[1:] != gt.shape:
        raise ValueError(f"masks must have shape (K, {gt.size}), got {masks.shape}")
    out = {}
    for g in interacting_gt_parts(gt, interacting, min_share):
        gm = gt == g
        if masks.shape[0] == 0:
            out[int(g)] = 0.0
            continue
        inter = (masks & gm[None]).sum(axis=1)
        union = (masks | gm[None]).sum(axis=1)
        out[int(g)] = float(np.max(inter / np.maximum(union, 1)))
    return out


def part_iou(labels: np.ndarray, gt_part: np.ndarray,
             interacting: np.ndarray | Iterable[int] | None = None,
             min_share: float = 0.1) -> float:
    """Mean over the interacting gt parts of their best-match IoU (NaN when none interacts)."""
    ious = per_part_iou(labels, gt_part, interacting, min_share)
    return float(np.mean(list(ious.values()))) if ious else float("nan")

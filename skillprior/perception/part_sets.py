"""What part extraction is configured with and gives: :class:`PartConfig`, the per-frame
:class:`PartEstimate` and an object's :class:`PartSet` (see :mod:`skillprior.perception.parts`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from skillprior.perception.grabcut import REFITS


class PerceptionWarning(UserWarning):
    """A flagged, non-fatal problem in part extraction (an object without parts, dropped rows)."""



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

"""Perception: point-cloud geometry, 3D GrabCut, and affordance-bearing parts from demonstrations.

* `skillprior.perception.local_features`: per-point local features, kNN graph, thin structures'
  edges.
* `skillprior.perception.environment`: the static environment (the table) as a partner.
* `skillprior.perception.grabcut`: GMM + Potts + min-cut segmentation from a seed.
* `skillprior.perception.parts`: interactions, per-frame part estimates, clustering, matching.
* `skillprior.perception.metrics`: extracted parts scored against the affordance parts.
"""

from skillprior.perception.environment import box_surface, environment_clouds
from skillprior.perception.grabcut import (
    GrabCutResult,
    grabcut,
    grabcut_features,
    min_cut,
    potts_edges,
)
from skillprior.perception.local_features import (
    PointFeatures,
    edge_normals,
    knn_graph,
    point_features,
)
from skillprior.perception.metrics import PartScore, score_parts
from skillprior.perception.parts import (
    MatchReport,
    PartConfig,
    PartSet,
    PerceptionWarning,
    bhattacharyya,
    extract_parts,
    match_parts,
    part_iou,
)

__all__ = [
    "GrabCutResult",
    "MatchReport",
    "PartConfig",
    "PartScore",
    "PartSet",
    "PerceptionWarning",
    "PointFeatures",
    "bhattacharyya",
    "box_surface",
    "edge_normals",
    "environment_clouds",
    "extract_parts",
    "grabcut",
    "grabcut_features",
    "knn_graph",
    "match_parts",
    "min_cut",
    "part_iou",
    "point_features",
    "potts_edges",
    "score_parts",
]

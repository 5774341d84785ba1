"""Perception: point-cloud geometry, 3D GrabCut, and affordance-bearing parts from demonstrations.

* `skillprior.perception.local_features`: per-point local features, kNN graph, thin structures'
  edges.
* `skillprior.perception.environment`: the static environment (the table) as a partner.
* `skillprior.perception.grabcut`: GMM + Potts + min-cut segmentation from a seed.
* `skillprior.perception.parts`: part extraction from one demonstration (the pipeline), on
  `~skillprior.perception.interactions`, `~skillprior.perception.part_gaussians` and
  `~skillprior.perception.part_clusters`; its types in `~skillprior.perception.part_sets`.
* `skillprior.perception.part_matching`: parts matched across a task's demonstrations.
* `skillprior.perception.part_iou`: extracted parts scored against ground-truth parts.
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
from skillprior.perception.part_gaussians import bhattacharyya
from skillprior.perception.part_iou import part_iou
from skillprior.perception.part_matching import MatchReport, match_parts
from skillprior.perception.part_sets import PartConfig, PartSet, PerceptionWarning
from skillprior.perception.parts import extract_parts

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

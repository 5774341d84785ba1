"""Object features φ (part bounding boxes in the task frame) and their meta features ϕ.

Paper Sec. III-B. Each object's feature parts are the whole object (part 1, all its points) and
then its labelled parts (affordance parts, or parts extracted from the demonstrations), six
features each: M = 6 · Σ_k (1 + n_parts_k). Per demo and skill segment: :func:`object_features`
→ values (M,) and
:class:`FeatureInfo` (M), :func:`meta_features` → (3, M, 8). Per task: :func:`stack_demos` →
Φ (M, N) and meta (3, N, M, 8). Labels and the meta prior's pool: :func:`relevance_labels` →
(3, M) bool, :func:`meta_prior_pool` → rows (n, 8), labels (n,). All numpy float64.
"""

from skillprior.features.meta import (
    N_COMPONENTS,
    N_META,
    SegmentFeatures,
    StackedFeatures,
    meta_features,
    segment_features,
    stack_demos,
)
from skillprior.features.object import FeatureInfo, ObjectParts, object_features
from skillprior.features.relevance import (
    MetaPool,
    UnmatchedTermWarning,
    meta_prior_pool,
    relevance_labels,
)

__all__ = [
    "N_COMPONENTS",
    "N_META",
    "FeatureInfo",
    "MetaPool",
    "ObjectParts",
    "SegmentFeatures",
    "StackedFeatures",
    "UnmatchedTermWarning",
    "meta_features",
    "meta_prior_pool",
    "object_features",
    "relevance_labels",
    "segment_features",
    "stack_demos",
]

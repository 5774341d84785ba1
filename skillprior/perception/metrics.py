"""Extracted parts scored against the ground-truth affordance regions of the task.

The rule (fixed before any benchmark was run on it)
---------------------------------------------------
Every object that the task gives affordance parts (``Task.affordance_parts[slot]``, e.g. the
cup's bottom and the can's top in place; a distractor has none) is scored in every
demonstration, whether or not the extractor found anything on it: *which* objects and parts are
scored is fixed by the task's ground truth, never by the extractor's own interaction seeds.

For one object instance with A ground-truth affordance parts G_1..G_A (point masks, from
``Task.affordance_labels``; the whole object is *not* an affordance part and is never scored)
and K extracted parts E_1..E_K (point masks):

* the extracted parts are assigned to the affordance parts one-to-one, maximising the summed IoU
  (Hungarian method); an extracted part serves at most one affordance part, and extracted parts
  left over are counted (``extra_parts``) but not scored;
* an affordance part with a partner E scores IoU |E ∩ G| / |E ∪ G|, precision |E ∩ G| / |E| and
  recall |E ∩ G| / |G| (of points); one without a partner (no extracted parts, fewer extracted
  than affordance parts, or only disjoint ones) scores 0 on all three;
* the object's IoU, precision and recall are the means over its affordance parts.

A task's ``mean_part_iou`` (and precision, recall) is the mean over its scored object instances
(demos × objects with affordance parts); a missed object counts 0, so the number of scored
objects (``scored_objects``) is known before extraction runs. A segmentation that returns the
whole object as its part scores |G| / |object| (small for a small affordance region), with
recall 1 and that same low precision: the whole object earns nothing for being whole.

API
---
* ``score_parts(extracted, affordance, n_affordance=None) -> PartScore``: ``extracted`` (K, P)
  bool masks or (P,) int labels (-1 = no part); ``affordance`` (P,) int, the index of the
  affordance part of each point (-1 = in none); ``n_affordance`` the number A of affordance
  parts (default: 1 + the largest label; a part with no point raises).
* ``PartScore``: per affordance part ``iou``, ``precision``, ``recall`` (A,) and ``matched``
  (A,) (the extracted part's index, -1 = missed), ``extra_parts``, and the object means.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = ["PartScore", "as_masks", "score_parts"]


@dataclass(frozen=True)
class PartScore:
    """The score of one object instance's extracted parts (A affordance parts, K extracted)."""

    iou: np.ndarray  # (A,) float
    precision: np.ndarray  # (A,) float
    recall: np.ndarray  # (A,) float
    matched: np.ndarray  # (A,) int, index of the extracted part assigned (-1 = missed)
    n_extracted: int  # K
    extra_parts: int  # extracted parts assigned to no affordance part

    @property
    def mean_iou(self) -> float:
        return float(np.mean(self.iou))

    @property
    def mean_precision(self) -> float:
        return float(np.mean(self.precision))

    @property
    def mean_recall(self) -> float:
        return float(np.mean(self.recall))


def as_masks(extracted: np.ndarray, n_points: int) -> np.ndarray:
    """(K, P) bool masks from masks or (P,) int labels (-1 = no part; label k = part k)."""
    e = np.asarray(extracted)
    if e.ndim == 2:
        if e.shape[1] != n_points:
            raise ValueError(f"extracted masks must have shape (K, {n_points}), got {e.shape}")
        return e.astype(bool)
    if e.shape != (n_points,):
        raise ValueError(f"extracted labels must have shape ({n_points},), got {e.shape}")
    e = e.astype(np.int64)
    k = int(e.max()) + 1 if e.size and e.max() >= 0 else 0
    return e[None] == np.arange(k)[:, None]


def score_parts(extracted: np.ndarray, affordance: np.ndarray,
                n_affordance: int | None = None, allow_empty: bool = False) -> PartScore:
    """Score extracted parts against the affordance parts of one object (see the module doc).

    An affordance part with no point in the cloud raises ValueError, unless ``allow_empty``:
    then it scores 0 (IoU, precision, recall; unmatched), like a part that was missed — the
    case of a perceived model that never saw the part (a single view of a held knife's blade).
    """
    aff = np.asarray(affordance)
    if aff.ndim != 1 or not np.issubdtype(aff.dtype, np.integer):
        raise ValueError(f"affordance must be a (P,) int array, got {aff.dtype} {aff.shape}")
    if aff.size and aff.min() < -1:
        raise ValueError("affordance labels must be -1 (no part) or a part index >= 0")
    n_aff = (int(aff.max()) + 1 if aff.size else 0) if n_affordance is None else int(n_affordance)
    if n_aff < 1:
        raise ValueError("an object scored needs at least one affordance part")
    if aff.size and aff.max() >= n_aff:
        raise ValueError(f"affordance label {int(aff.max())} >= n_affordance={n_aff}")
    gt = aff[None] == np.arange(n_aff)[:, None]  # (A, P)
    sizes = gt.sum(axis=1)
    if np.any(sizes == 0) and not allow_empty:
        raise ValueError(f"affordance parts {np.nonzero(sizes == 0)[0].tolist()} have no point")
    ex = as_masks(extracted, aff.size)  # (K, P)
    inter = (gt[:, None] & ex[None]).sum(axis=2).astype(np.float64)  # (A, K)
    union = (gt[:, None] | ex[None]).sum(axis=2).astype(np.float64)
    iou_all = inter / np.maximum(union, 1.0)
    iou = np.zeros(n_aff)
    precision = np.zeros(n_aff)
    recall = np.zeros(n_aff)
    matched = np.full(n_aff, -1, np.int64)
    if ex.shape[0]:
        rows, cols = linear_sum_assignment(iou_all, maximize=True)
        for a, k in zip(rows, cols, strict=True):
            if inter[a, k] == 0:  # a disjoint partner is a miss
                continue
            matched[a] = k
            iou[a] = iou_all[a, k]
            precision[a] = inter[a, k] / ex[k].sum()
            recall[a] = inter[a, k] / sizes[a]
    return PartScore(iou=iou, precision=precision, recall=recall, matched=matched,
                     n_extracted=int(ex.shape[0]),
                     extra_parts=int(ex.shape[0] - np.sum(matched >= 0)))

"""Extracted parts scored against ground-truth parts: the best-match IoU per gt part.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from skillprior.perception.interactions import interacting_gt_parts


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

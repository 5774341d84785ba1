"""Collisions the kinematic executor can see: object boxes that overlap, objects in the table.

:func:`collisions` is the demonstrator's test on a :class:`~skillprior.sim.tasks.rollouts.Rollout`:
the objects' world-axis boxes, sample by sample.
"""

from __future__ import annotations

import numpy as np

from skillprior.sim.tasks.rollouts import Rollout


def collisions(rollout: Rollout, segment: tuple[int, int], allowed: frozenset,
               tol: float) -> tuple[list[str], float]:
    """Pairs of objects that may not touch whose boxes overlap by more than ``tol`` during
    ``segment`` (the demonstrator's test), and the deepest point below the table (m, ≥ 0)."""
    s, e = segment
    boxes = {slot: rollout.geometry[slot].bounds_along(T[s:e + 1])
             for slot, T in rollout.poses.items()}
    hits = []
    slots = sorted(boxes)
    for i, a in enumerate(slots):
        for b in slots[i + 1:]:
            if (a, b) in allowed or (b, a) in allowed:
                continue
            (lo_a, hi_a), (lo_b, hi_b) = boxes[a], boxes[b]
            overlap = np.minimum(hi_a, hi_b) - np.maximum(lo_a, lo_b)
            if np.any(np.all(overlap > tol, axis=1)):
                hits.append(f"{a}-{b}")
    depth = max(0.0, max(float(rollout.table_z - lo[:, 2].min()) for lo, _ in boxes.values()))
    return hits, depth

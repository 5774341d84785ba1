"""Part matching across the demonstrations of a task: one prototype per object slot, the
others' parts assigned to its by the Hungarian method (:func:`match_parts`).
"""

from __future__ import annotations

import dataclasses
import logging
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.optimize import linear_sum_assignment

from skillprior.perception.part_gaussians import bhattacharyya_matrix, fit_part_gaussian
from skillprior.perception.part_sets import PartSet

log = logging.getLogger(__name__)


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

"""Affordance-bearing parts of objects from demonstrations (Kroemer & Sukhatme, Sec. III-A, V-A).

Pipeline per demonstration (`extract_parts`)
--------------------------------------------
1. Interactions. The trajectories are subsampled at 1 Hz (the first sample at or after each whole
   second from the start, plus the last sample, see below). In every kept frame and for every
   ordered pair of objects (A, B), a point of A interacts with B when it lies within 2 cm of a
   point of B and the inner product of the two points' normals, both in ``base_link``, is below
   -0.5 (`skillprior.perception.interactions.interacting_points`). Two additions of ours, both
   on by default:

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
* ``PartSet`` (`skillprior.perception.part_sets`, with ``PartConfig``): ``labels`` (P,) int
  (-1 = no part), ``n_parts``, ``masks`` (K, P) bool, ``means`` (K, 6) and ``covs`` (K, 6, 6) of
  [position, normal] in the object frame (regularised), ``rest_*``, ``interacted``,
  ``interacting`` (P,) bool (every seed point), ``estimates``, ``notes``.
* ``match_parts(demos: list[dict[name, PartSet]], by="key") -> (list[dict[name, PartSet]],
  MatchReport)`` (`skillprior.perception.part_matching`); ``by="order"`` pairs the objects of
  the demos by position (object sets whose names differ), ``"key"`` by name.
* ``part_iou(labels, gt_part, interacting=None) -> float`` (`skillprior.perception.part_iou`):
  the best-match IoU of each interacting gt part with any predicted part, averaged
  (`per_part_iou` gives them per gt part).
* ``bhattacharyya(mean1, cov1, mean2, cov2)`` / ``bhattacharyya_matrix`` and
  ``fit_part_gaussian(points, normals, mask)`` (`skillprior.perception.part_gaussians`);
  ``reorder_parts(ps, choice)`` (`skillprior.perception.part_matching`) selects, reorders or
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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.spatial import cKDTree

from skillprior.geometry import quat_to_matrix
from skillprior.perception.grabcut import UnaryCache, grabcut, grabcut_features, potts_edges
from skillprior.perception.interactions import (
    interacting_gt_parts,
    interacting_pair,
    interacting_points,
    subsample_frames,
)
from skillprior.perception.local_features import MIN_POINTS, edge_normals, knn_graph, point_features
from skillprior.perception.part_clusters import cluster_estimates
from skillprior.perception.part_gaussians import fit_part_gaussian
from skillprior.perception.part_sets import PartConfig, PartEstimate, PartSet, PerceptionWarning

log = logging.getLogger(__name__)


def _warn(msg: str) -> None:
    log.debug(msg)  # shown as a warning: not logged twice
    warnings.warn(msg, PerceptionWarning, stacklevel=3)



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
                hits[a, b], hits[b, a] = interacting_pair(
                    pa, na, pb, nb, cfg.distance, cfg.normal_dot, tree_a=ta, tree_b=tb,
                    edges_a=ea, edges_b=eb)
            for e, (pe, ne, te) in env_trees.items():
                hits[a, e] = interacting_pair(pa, na, pe, ne, cfg.distance, cfg.normal_dot,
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

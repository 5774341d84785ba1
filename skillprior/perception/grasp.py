"""The held object and its grasp from the hand's motion and the segments (no simulator truth).

The object in the hand moves with the hand's forward kinematics; the rest stay on the table.
:func:`find_held` takes the table-top segments of every frame and the hand's poses (F, 4, 4):

1. candidates: the segments of the first frame with at least ``min_points`` points within
   ``hand_distance`` of the hand (the gripper's tool frame);
2. co-motion: each candidate's centroid in the hand's frame, and in every later frame the
   segment whose centroid, in the hand's frame, is nearest to it (within ``follow_distance``);
   the candidate followed in the most frames is the held object (ties: more points near the
   hand). Its share of followed frames is :attr:`HeldObject.co_motion`.

:func:`estimate_grasp` registers the held object's model (its own frame) to the union of its
segments mapped into the hand's frame (the in-hand views of all frames fused), from hypotheses
upright (as the object stood on the table, turned about the vertical) or along the hand's axes
(see its docstring). A nearly round object (a cup) fits equally well at any turn about its
axis: its grasp is then known up to that turn. A tool the hand mostly hides (a knife whose
blade lies under the gripper, its handle's end seen in one frame) fits as well end over end or
slid along itself: the fits are then judged by every in-hand picture's free space
(:mod:`skillprior.perception.free_space`): a fit that puts the model where the camera saw
through it (the table behind) is contradicted, points behind the measured surface or the
robot's own pixels say nothing. When the pictures contradict the registration's choice, the
fit with the most net evidence (points seen less points seen through) among many more
hypotheses wins over it if clearly better.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from skillprior.geometry import transform_points
from skillprior.perception.free_space import DepthView, FreeSpaceScore, free_space_score
from skillprior.perception.segmentation import TableTopSegmentation
from skillprior.perception.tracking import TrackerConfig, TrackingModel, fit_quality, register
from skillprior.point_clouds import voxel_downsample

__all__ = ["GraspEstimate", "HeldObject", "estimate_grasp", "find_held"]


@dataclass(frozen=True)
class HeldObject:
    """``clusters``: per frame the held object's segment (−1: none followed); ``co_motion``:
    the share of frames it was followed in; ``near_hand``: its points near the hand at frame 0."""

    clusters: np.ndarray
    co_motion: float
    near_hand: int


def find_held(segs: Sequence[TableTopSegmentation], points: Sequence[np.ndarray],
              hand: np.ndarray, *, hand_distance: float = 0.06, follow_distance: float = 0.03,
              min_points: int = 30) -> HeldObject | None:
    """The segment that moves with the hand (see the module docstring); None if no segment
    of the first frame is near the hand. ``points``: per frame the (H, W, 3) measured points
    the segmentation labelled; ``hand`` (F, 4, 4)."""
    hand = np.asarray(hand, dtype=np.float64)
    if len(segs) != len(points) or hand.shape != (len(segs), 4, 4):
        raise ValueError(f"{len(segs)} segmentations, {len(points)} pictures and hand "
                         f"{hand.shape}: need one of each per frame")
    seg0, pts0 = segs[0], np.asarray(points[0])
    tip = hand[0, :3, 3]
    candidates = []
    for c in range(seg0.n_clusters):
        cloud = seg0.cluster_points(pts0, c)
        near = int(np.sum(np.linalg.norm(cloud - tip, axis=1) <= hand_distance))
        if near >= min_points:
            candidates.append((c, near))
    if not candidates:
        return None
    best = None
    for c, near in candidates:
        ref = transform_points(np.linalg.inv(hand[0]), seg0.centroids[c])
        chosen = [c]
        for f in range(1, len(segs)):
            cents = segs[f].centroids
            if len(cents) == 0:
                chosen.append(-1)
                continue
            d = np.linalg.norm(transform_points(np.linalg.inv(hand[f]), cents) - ref, axis=1)
            k = int(np.argmin(d))
            chosen.append(k if d[k] <= follow_distance else -1)
        chosen = np.asarray(chosen, dtype=np.int64)
        score = (int(np.sum(chosen >= 0)), near)
        if best is None or score > best[0]:
            best = (score, chosen, near)
    (followed, _), chosen, near = best
    return HeldObject(clusters=chosen, co_motion=followed / len(segs), near_hand=near)


def _upright_icp(model: TrackingModel, cloud: np.ndarray, seed: np.ndarray, up: np.ndarray,
                 schedule: Sequence[float], iterations: int, height: float) -> np.ndarray:
    """``seed`` (4, 4 T_hand_model, its z along ``up``) refined by ICP over a turn about
    ``up`` and a horizontal translation (the model stays upright, its origin at ``height``
    along ``up``): point-to-point, each step the closed-form 2-D rotation in the plane normal
    to ``up``."""
    T = seed.copy()
    T[:3, 3] += (height - T[:3, 3] @ up) * up
    z = up / np.linalg.norm(up)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(z, helper)
    e1 /= np.linalg.norm(e1)
    B = np.stack([e1, np.cross(z, e1), z])  # rows: the plane's axes and up
    for distance in schedule:
        for _ in range(iterations):
            inv = np.linalg.inv(T)
            d, j = model._kdtree.query(transform_points(inv, cloud), distance_upper_bound=distance)
            ok = np.isfinite(d)
            if ok.sum() < 3:
                return T
            src = transform_points(T, model.points[j[ok]]) @ B.T  # the model's matches, posed
            dst = cloud[ok] @ B.T
            ms, md = src.mean(axis=0), dst.mean(axis=0)
            a, b = src[:, :2] - ms[:2], dst[:, :2] - md[:2]
            angle = np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]),
                               np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
            c, s_ = np.cos(angle), np.sin(angle)
            R2 = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
            step = np.eye(4)
            step[:3, :3] = B.T @ R2 @ B
            step[:3, 3] = B.T @ (md - R2 @ ms)
            T = step @ T
            T[:3, 3] += (height - T[:3, 3] @ up) * up
            if abs(angle) < 1e-6 and np.linalg.norm(md - R2 @ ms) < 1e-6:
                break
    return T


def _rotations_about(z: np.ndarray, steps: int) -> list[np.ndarray]:
    """``steps`` rotations (3, 3) whose third column is ``z``, turned about it evenly."""
    z = np.asarray(z, np.float64) / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x0 = np.cross(z, helper)
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(z, x0)
    out = []
    for k in range(steps):
        a = 2 * np.pi * k / steps
        x = np.cos(a) * x0 + np.sin(a) * y0
        out.append(np.stack([x, np.cross(z, x), z], axis=1))
    return out


@dataclass(frozen=True)
class GraspEstimate:
    """``T_hand_model`` (4, 4); ``fitness`` and ``rmse`` of the fused in-hand cloud against the
    posed model; ``upright``: the model's z along the table's normal; ``see_through`` and
    ``consistency``: the :class:`~skillprior.perception.free_space.FreeSpaceScore` shares of
    the chosen fit in the in-hand pictures (0 without pictures); ``hypotheses``: how many fits
    the pictures judged (1: the registration's, which they did not contradict);
    ``by_free_space``: the free space chose another fit than the registration's own choice;
    ``registered_see_through``: the registration's choice's ``see_through``."""

    T_hand_model: np.ndarray
    fitness: float
    rmse: float
    upright: bool
    see_through: float = 0.0
    consistency: float = 0.0
    hypotheses: int = 0
    by_free_space: bool = False
    registered_see_through: float = 0.0


def _principal_flips(points: np.ndarray) -> list[np.ndarray]:
    """The three half turns (4, 4, model frame) about the principal axes of ``points`` (P, 3)
    through their centroid: the poses a nearly symmetric partial view cannot tell apart."""
    c = points.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((points - c).T))
    out = []
    for k in range(3):
        a = vecs[:, k]
        R = 2.0 * np.outer(a, a) - np.eye(3)  # the half turn about a
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, c - R @ c
        out.append(T)
    return out


def estimate_grasp(model_points: np.ndarray, clouds_hand: Sequence[np.ndarray],
                   up_hand: np.ndarray, config: TrackerConfig | None = None, *,
                   views: Sequence[DepthView] = (), hands: np.ndarray | None = None,
                   yaw_steps: int = 12, free_yaw_steps: int = 4,
                   upright_slack: float = 1.5, fitness_margin: float = 0.1,
                   contradicted: float = 0.02, explain_margin: float = 0.05,
                   evidence_margin: float = 0.02,
                   free_space_margin: float = 0.01, free_space_px: int = 2,
                   anchor_spacing: float = 0.03, search_yaw_steps: int = 36,
                   seed_fitness: float = 0.5, refine: int = 16) -> GraspEstimate:
    """The grasp (:class:`GraspEstimate`): the model (``model_points`` (P, 3), its frame)
    registered to the union of ``clouds_hand`` (each (Q_f, 3) in the hand's frame), then
    checked against the pictures ``views`` (:class:`~skillprior.perception.free_space.DepthView`,
    every in-hand picture, with the hand's poses ``hands`` (V, 4, 4) ``T_base_hand`` at them).

    Registration. Hypotheses, each centred on the fused cloud: *upright* ones (the model's z
    along ``up_hand``, (3,) the table's normal in the hand's frame at the first frame: the
    object held as it stood on the table) at ``yaw_steps`` turns, refined over a turn about the
    vertical and a horizontal translation with the model's top (99th percentile of its z) at
    the fused cloud's top along ``up_hand``; *free* ones (the model's z along each of the hand's
    six axis directions, ``free_yaw_steps`` turns each) refined by the tracker's 6-DoF
    registration (every result kept, however poor). Each family's best is the smallest RMS
    distance among those within 0.02 of its best fitness; the upright one wins unless the free
    one explains more of the cloud (fitness higher by ``fitness_margin``) or fits it more
    closely by the factor ``upright_slack`` (fewer degrees of freedom fit less closely: in pour
    an upside-down bottle fitted its in-hand views with 0.95 of their points, the upright one
    with 0.84-0.87, the single-view model lacking the back of its shoulder).

    Free space (with ``views``). A partial view of a tool (a knife's handle end, its blade
    hidden under the gripper) fits the model as well end over end or slid along itself. The
    chosen fit is posed by each hand pose into each picture
    (:func:`~skillprior.perception.free_space.free_space_score`, ``free_space_margin`` and
    ``free_space_px``). If the camera saw through at most ``contradicted`` of its posed points,
    the pictures agree with it and it stands. Otherwise more hypotheses are judged: the fused
    cloud's centroid at anchors ``anchor_spacing`` apart over the model's footprint, upright at
    ``search_yaw_steps`` turns, and the chosen fit's half turns about the model's principal
    axes at the same anchors; the ``refine`` seeds with the most evidence among those that
    explain at least ``seed_fitness`` of the cloud are kept, each as it is and refined by ICP.
    Of these and the registration's fits, those that explain the cloud nearly as well as the
    chosen fit (fitness at least its own less ``explain_margin``, RMS distance at most
    ``upright_slack`` times its own) compete: the one with the most net evidence (points
    seen less points seen through, :attr:`FreeSpaceScore.consistency`) wins if its evidence
    exceeds the chosen fit's by more than ``evidence_margin``."""
    cfg = dataclasses.replace(config or TrackerConfig(), min_fitness=0.0, max_rmse=1.0)
    model = TrackingModel(model_points, cfg)
    cloud = np.concatenate([np.asarray(c, np.float64).reshape(-1, 3) for c in clouds_hand])
    if len(cloud) < cfg.min_points:
        raise ValueError(f"the held object's in-hand clouds have {len(cloud)} points: need "
                         f"at least {cfg.min_points}")
    views = list(views)
    if views and (hands is None or np.shape(hands) != (len(views), 4, 4)):
        raise ValueError(f"{len(views)} views need hands (V, 4, 4), got "
                         f"{None if hands is None else np.shape(hands)}")
    cloud, _ = voxel_downsample(cloud, cfg.voxel)
    up = np.asarray(up_hand, np.float64) / np.linalg.norm(up_hand)
    centre = model.points.mean(axis=0)

    def seed(R: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = cloud.mean(axis=0) - R @ centre
        return T

    def scored(poses: list[np.ndarray], upright: bool) -> list[tuple]:
        return [(T, *fit_quality(model, cloud, T), upright) for T in poses]

    def best(fits: list[tuple]) -> tuple:
        top = max(f for _, f, _, _ in fits)
        near = [x for x in fits if x[1] >= top - 0.02 and np.isfinite(x[2])]
        return min(near, key=lambda x: x[2]) if near else fits[0]

    # the height: the model's top (its origin is on its bottom, z up) at the in-hand cloud's
    # top; both views look down on the object and see its top, while the in-hand views miss
    # its lower part (a cylinder's sides fit at any height: centring the model on the in-hand
    # cloud left place's cup 10-30 mm high)
    height = float(np.percentile(cloud @ up, 99) - np.percentile(model.points[:, 2], 99))

    def upright_fit(T: np.ndarray, schedule: Sequence[float] = cfg.schedule) -> np.ndarray:
        return _upright_icp(model, cloud, T, up, schedule, cfg.iterations, height)

    uprights = scored([upright_fit(seed(R)) for R in _rotations_about(up, yaw_steps)], True)
    frees = scored([register(model, cloud, seed(R)).pose
                    for axis in np.concatenate([np.eye(3), -np.eye(3)])
                    for R in _rotations_about(axis, free_yaw_steps)], False)
    upright, free = best(uprights), best(frees)
    if (free[1] > upright[1] + fitness_margin
            or (free[2] * upright_slack < upright[2] and free[1] >= upright[1] - 0.02)):
        chosen = free
    else:
        chosen = upright
    if not views:
        return GraspEstimate(chosen[0], float(chosen[1]), float(chosen[2]), chosen[3])
    hands = np.asarray(hands, np.float64)

    def evidence(T: np.ndarray) -> FreeSpaceScore:
        return free_space_score([transform_points(Hf @ T, model.points) for Hf in hands],
                                views, free_space_margin, free_space_px)

    own = evidence(chosen[0])
    if own.see_through <= contradicted:  # the pictures agree with the registration
        return GraspEstimate(chosen[0], float(chosen[1]), float(chosen[2]), chosen[3],
                             own.see_through, own.consistency, 1, False, own.see_through)

    # more hypotheses: the fused cloud's centroid at anchors over the whole model (a partial
    # view fits a tool's handle or blade anywhere along it), upright ones at every turn, and
    # the chosen fit's half turns about the model's principal axes
    mean = cloud.mean(axis=0)
    foot = model.points.copy()
    foot[:, 2] = 0.0
    anchors, _ = voxel_downsample(foot, anchor_spacing)
    anchors[:, 2] = centre[2]

    def at(R: np.ndarray, anchor: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, mean - R @ anchor
        return T

    seeds = []
    for R in _rotations_about(up, search_yaw_steps):
        for anchor in anchors:
            T = at(R, anchor)
            T[:3, 3] += (height - T[:3, 3] @ up) * up
            seeds.append((T, True))
    for F in _principal_flips(model.points):
        R = (chosen[0] @ F)[:3, :3]
        if abs(R[:, 2] @ up) <= 0.99:  # (an upright one is among the turns above)
            seeds += [(at(R, anchor), False) for anchor in anchors]
    ranked = sorted(((evidence(T).consistency, k) for k, (T, _) in enumerate(seeds)
                     if fit_quality(model, cloud, T)[0] >= seed_fitness), reverse=True)
    local = [d for d in cfg.schedule if d <= anchor_spacing] or list(cfg.schedule[-1:])
    more = []
    for _, k in ranked[:refine]:
        T, is_up = seeds[k]
        more += scored([T, upright_fit(T, local) if is_up else register(model, cloud, T).pose],
                       is_up)
    fits = [x for x in [*uprights, *frees, *more]
            if x[1] >= chosen[1] - explain_margin and np.isfinite(x[2])
            and x[2] <= upright_slack * chosen[2]]
    judged = [(evidence(x[0]), x) for x in fits]
    score, top = max(judged, key=lambda j: (j[0].consistency, -j[1][2]), default=(own, chosen))
    if score.consistency > own.consistency + evidence_margin:
        return GraspEstimate(top[0], float(top[1]), float(top[2]), bool(top[3]),
                             score.see_through, score.consistency, len(judged), True,
                             own.see_through)
    return GraspEstimate(chosen[0], float(chosen[1]), float(chosen[2]), chosen[3],
                         own.see_through, own.consistency, len(judged), False, own.see_through)

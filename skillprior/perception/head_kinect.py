"""The robot's perception of one demonstration through its head Kinect.

Input: the head camera's pictures of the demonstration (rendered, noise-free, at the sample
indices the caller chose, e.g. 1 Hz plus the first and last sample), one extra picture of the
grasped object standing alone on the table (where it was before it was handed over), the hand's
forward kinematics, and — for scoring and the few steps listed below only — the simulator's
ids and true poses. Output: :class:`~skillprior.data.KinectFrames` and one
:class:`~skillprior.data.PerceivedObject` per object, as the task file stores them.

Per picture:

1. the Kinect noise model (:mod:`skillprior.perception.kinect`, seeded);
2. the robot's own pixels removed, as a real robot's self filter would from its model and
   joint states: here the rendered mask of the PR2's links, dilated by ``self_filter_px`` to
   cover the lateral noise (the one use of the simulator's ids outside scoring);
3. table-top segmentation (:mod:`skillprior.perception.segmentation`), scored per object by
   IoU against the ids (Hungarian matching).

Models (:mod:`skillprior.perception.single_view`): a non-held object's from the first frame,
the held object's from its own picture on the table; the segment is extruded down to the
fitted table plane and mapped into the object's frame by the object's true pose in that
picture (this only names the model's frame: everything downstream uses model and pose
together). Which segment is which object is decided at the model's picture by the nearest true
object centre (the user naming the objects) and from then on by the segments alone. The held
object stands alone in its picture, so its model unites every segment whose centroid lies
within ``naming_distance`` of its centre (`skillprior.perception.segmentation.clusters_within`):
a thin part can fall into a DBSCAN cluster of its own (a screwdriver's shaft, 63-94 of ~1150
points, in 3 of push's 15 demos, whose models then lacked the tip).

Tracking (:mod:`skillprior.perception.tracking`): the held object moves with the hand's
forward kinematics from its grasp, the paper's assumption; the grasp is the one the robot made
(a real robot would have tracked the pick-up; here the demos start with the object in the
hand, so it is the true grasp and the held object's pose error is that of the forward
kinematics: none). With ``register_held`` the grasp is instead registered to the held
object's segment in the first frame, seeded by the true grasp (on a place demo with a cup this
moved the estimate 11 mm and 14° away from the truth: the single-view model, extruded on the
table, fits the in-hand view worse than the grasp it started from). Its posed model explains
its points in every frame (within ``explain_distance``): they are removed before the other
objects' segments are associated, so that an object it pushes or touches keeps a clean
segment. Each other object takes, frame by frame, the segment nearest (centroid, within
``association_distance``) to its segment in the previous frame and is tracked through those
clouds from its true pose at the first frame (where its model's frame is defined); frames
without a segment are lost (the pose is carried). Poses between frames are interpolated (the
held object's in the hand's frame).

Without simulator truth (``PerceptionConfig.use_truth`` False, the default: what a real robot
can do, what :mod:`skillprior.perception.recorded` runs on recorded frames and what the
simulated datasets are perceived with unless ``perception_truth=true``) the four uses of the
truth above are replaced:

1. the self filter renders the PR2's URDF meshes at the recorded joints
   (:mod:`skillprior.perception.self_filter`: depth within ``self_filter_tolerance`` of the
   robot's rendered depth within ``self_filter_px`` pixels);
2. the objects on the table are named at the first frame by seeds (a point on or in each,
   what a user clicks, or a box around it:
   :func:`~skillprior.perception.segmentation.name_by_seeds`), the
   held object in its own picture by its seed (or, without one, every segment near the largest
   one), and in the demo by the hand: the segment that moves with the hand's forward
   kinematics (:func:`~skillprior.perception.grasp.find_held`);
3. each model's frame is its segment's (:func:`~skillprior.perception.object_frame.
   segment_frame`: on the table, z up, x the footprint's principal direction), and a
   table object's pose at the first frame is that frame;
4. the grasp is the hand-to-model transform registered to the held object's segments fused in
   the hand's frame, the fit chosen among its hypotheses by what every in-hand picture saw
   (the free space in front of the measured depth, away from the robot's own pixels:
   :func:`~skillprior.perception.grasp.estimate_grasp`).

With the truth given for scoring, ``settings["model_frames"]`` holds each model frame in the
object's true frame (``T_object_model``, 16 numbers row-major; identity with ``use_truth``), the
offset scoring maps true poses by, and ``settings["grasp_error"]`` the estimated grasp's error
(``mm``, ``deg``; ``adds_mm``: the mean distance of the posed model's points to the truly posed
model's nearest, blind to a round object's turn about its axis; ``axis_deg``: the model z's).

API
---
* ``PerceptionConfig``: frozen settings (noise, segmentation, extrusion, tracker, ...).
* ``perceive_demo(frames, model_view, ...) -> (KinectFrames, {slot: PerceivedObject})``.

Which of the file's models and poses the rest of the code works from (perceived or true) is
:mod:`skillprior.data.views`' choice (``select_inputs``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from skillprior.data import KinectFrames, PerceivedObject
from skillprior.data.frames import Frame
from skillprior.geometry import poses_to_xyzwxyz, transform_points
from skillprior.perception.free_space import DepthView
from skillprior.perception.grasp import estimate_grasp, find_held
from skillprior.perception.kinect import KinectNoise, apply_noise
from skillprior.perception.object_frame import segment_frame
from skillprior.perception.segmentation import (
    SegmentationConfig,
    TableTopSegmentation,
    clusters_in_box,
    clusters_within,
    name_by_seeds,
    name_clusters,
    segment_table_top,
    segmentation_iou,
)
from skillprior.perception.self_filter import SelfFilter, SelfFilterConfig
from skillprior.perception.single_view import ExtrusionConfig, SingleViewModel, extrude
from skillprior.perception.tracking import (
    TrackerConfig,
    TrackingModel,
    fit_quality,
    interpolate_poses,
    pose_errors,
    register,
    track_object,
)
from skillprior.point_clouds import voxel_downsample

__all__ = ["PerceptionConfig", "PerceptionError", "perceive_demo"]


class PerceptionError(RuntimeError):
    """An object could not be modelled (no segment of it in its model's picture)."""


@dataclass(frozen=True)
class PerceptionConfig:
    """Settings of :func:`perceive_demo` (metres).

    ``self_filter_px``: the robot mask's dilation (2 px: 2.5 σ of the lateral noise);
    ``naming_distance``: a segment's centroid at most this far from the object's true centre is that
    object at the model's picture; ``association_distance``: the furthest a segment's centroid may
    move between two frames (1 s apart at 1 Hz) and stay the same object; ``explain_distance``:
    points this close to the held object's posed model are its (the tracker's inlier distance);
    ``voxel``: the stored clouds' spacing; ``use_truth`` (default False): the simulator's robot
    mask, ids and true poses name, frame and grasp the objects (False: the truth-free steps of the
    module docstring: ``self_filter_tolerance``, ``hand_distance`` and ``follow_distance`` are
    theirs, see :func:`~skillprior.perception.grasp.find_held`; ``grasp_free_space``: the grasp's
    fits are checked against every in-hand picture's free space, see
    :func:`~skillprior.perception.grasp.estimate_grasp`).
    """

    noise: KinectNoise = field(default_factory=KinectNoise)
    segmentation: SegmentationConfig = field(default_factory=SegmentationConfig)
    extrusion: ExtrusionConfig = field(default_factory=ExtrusionConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    self_filter_px: int = 2
    self_filter_tolerance: float = 0.02
    naming_distance: float = 0.1
    association_distance: float = 0.1
    explain_distance: float = 0.01
    voxel: float = 0.005
    register_held: bool = False
    use_truth: bool = False
    hand_distance: float = 0.06
    follow_distance: float = 0.03
    grasp_free_space: bool = True

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class _View:
    """One picture after noise, self filter and segmentation (scores 0 without truth)."""

    frame: Frame  # noisy
    exclude: np.ndarray  # (H, W) bool
    seg: TableTopSegmentation
    iou: dict[str, float]
    visible: dict[str, int]


def _see(raw: Frame, cfg: PerceptionConfig, rng: np.random.Generator, robot: Callable,
         object_ids: Mapping[str, int] | None, slots: Sequence[str]) -> _View:
    """``robot(raw, noisy) -> (H, W) bool`` the self filter's pixels."""
    frame = apply_noise(raw, cfg.noise, rng)
    exclude = robot(raw, frame)
    seg = segment_table_top(frame.points, frame.valid, cfg.segmentation, exclude=exclude,
                            rng=np.random.default_rng(rng.integers(2**63)))
    if object_ids is None:
        return _View(frame, exclude, seg, {n: 0.0 for n in slots}, {n: 0 for n in slots})
    score = segmentation_iou(seg.labels, frame.segmentation, object_ids, frame.valid)
    visible = {n: int(np.sum(frame.valid & (frame.segmentation == i)))
               for n, i in object_ids.items()}
    return _View(frame, exclude, seg, score.iou, visible)


def _truth_mask(robot_ids: Sequence[int], px: int) -> Callable:
    def robot(raw: Frame, frame: Frame) -> np.ndarray:
        mask = np.isin(raw.segmentation, np.asarray(list(robot_ids), dtype=np.int64)) & raw.valid
        if px > 0:
            mask = ndimage.binary_dilation(mask, structure=np.ones((3, 3), bool), iterations=px)
        return mask
    return robot


def _urdf_mask(self_filter: SelfFilter, joints: Mapping[str, float]) -> Callable:
    def robot(raw: Frame, frame: Frame) -> np.ndarray:
        return self_filter.mask(frame.depth, frame.valid, joints, frame.T_base_camera,
                                frame.intrinsics)
    return robot


def _extruded(view: _View, clusters: int | Sequence[int], cfg: PerceptionConfig,
              slot: str) -> SingleViewModel:
    """The single-view model (``base_link``) of ``slot`` from the union of ``clusters`` (one
    index or several; −1 / none: PerceptionError)."""
    clusters = [clusters] if isinstance(clusters, (int, np.integer)) else list(clusters)
    clusters = [int(c) for c in clusters if int(c) >= 0]
    if not clusters:
        raise PerceptionError(f"{slot}: no segment of it in its model's picture")
    points = np.concatenate([view.seg.cluster_points(view.frame.points, c) for c in clusters])
    try:
        return extrude(points, view.frame.camera_origin, view.seg.plane, cfg.extrusion)
    except ValueError as err:
        raise PerceptionError(f"{slot}: {err}") from err


def _slot_key(k: str):
    return int(k[1:]) if k[1:].isdigit() else k


def perceive_demo(
    frames: Sequence[tuple[int, Frame]],
    model_view: tuple[str, Frame, np.ndarray | None],
    *,
    times: np.ndarray,
    hand: np.ndarray,
    held: str,
    rng: np.random.Generator,
    config: PerceptionConfig | None = None,
    joints: Sequence[Mapping[str, float]] | None = None,
    model_view_joints: Mapping[str, float] | None = None,
    seeds: Mapping[str, np.ndarray] | None = None,
    model_view_seed: np.ndarray | None = None,
    true_poses: Mapping[str, np.ndarray] | None = None,
    centres: Mapping[str, np.ndarray] | None = None,
    object_ids: Mapping[str, int] | None = None,
    robot_ids: Sequence[int] | None = None,
    label_points: Callable[[str, np.ndarray], np.ndarray] | None = None,
    fallback: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> tuple[KinectFrames, dict[str, PerceivedObject]]:
    """What the robot perceives of one demonstration (see the module docstring).

    ``frames``: (sample index, frame), indices increasing, the first one 0; ``model_view``:
    (slot, frame, T_base_object or None) the held object's picture on the table; ``times`` (T,)
    and ``hand`` (T, 4, 4): the samples' times and the hand's forward kinematics; ``held``: the
    grasped slot (held throughout); ``rng``: the noise's and RANSAC's randomness.

    Truth-free inputs (``config.use_truth`` False): ``joints`` per frame and
    ``model_view_joints`` (name → position: the self filter's), ``seeds`` (slot → (3,) a point
    on or in each object not held, ``base_link``, at frame 0: the user's click; or (2, 3) an
    axis-aligned box around it, min and max corners) and ``model_view_seed`` ((3,) or (2, 3)
    the same for the held object in its picture: a box names every segment with points inside
    it; None: every segment near the largest one there). A box holding no segment's point, or
    two objects' boxes that overlap, raise :class:`PerceptionError` naming the object.

    Truth (scoring; with ``use_truth`` also the four inputs the module docstring lists):
    ``true_poses`` slot → (T, 4, 4); ``centres`` slot → (T, 3) the true object centres;
    ``object_ids`` slot → simulator id and ``robot_ids``; ``label_points(slot, points (Q, 3)
    object frame) -> (Q,) int64`` ground-truth part labels. Without them nothing is scored:
    ``iou`` and ``visible`` are 0 (no frame counts as truly seen), ``model_gt_part`` −1, and
    the model frames unknown.

    ``fallback``: slot → (points, normals) in the object frame, the model used for an object
    that is not held and has no segment in the first frame (e.g. a spatula flatter than the
    segmentation's 1 cm ``min_height``): its points get ``model_kind`` 3, it is never tracked
    (every frame lost; its pose is the true one at frame 0, truth-free or not), and
    ``settings["unsegmented"]`` names it. Without one such an object raises
    :class:`PerceptionError`.
    """
    cfg = config or PerceptionConfig()
    truth = cfg.use_truth
    if truth:
        missing = [n for n, v in (("true_poses", true_poses), ("centres", centres),
                                  ("object_ids", object_ids), ("robot_ids", robot_ids))
                   if v is None]
        if missing or model_view[2] is None:
            raise ValueError(f"use_truth needs {', '.join(missing) or 'model_view[2]'}")
        slots = sorted(true_poses, key=_slot_key)
    else:
        if joints is None or model_view_joints is None:
            raise ValueError("truth-free perception needs joints (per frame) and "
                             "model_view_joints for the self filter")
        if len(joints) != len(frames):
            raise ValueError(f"joints: {len(joints)} entries for {len(frames)} frames")
        seeds = dict(seeds or {})
        slots = sorted({held, *seeds} - {None}, key=_slot_key)
        if held in seeds:
            raise ValueError(f"seeds: the held object {held!r} is found by the hand, not seeded")
    if true_poses is not None and sorted(true_poses, key=_slot_key) != slots:
        raise ValueError(f"true_poses has {sorted(true_poses)}, the objects are {slots}")
    if held not in slots:
        raise ValueError(f"held {held!r} is not one of the objects {slots}")
    index = np.asarray([t for t, _ in frames], dtype=np.int64)
    if len(index) == 0 or index[0] != 0 or np.any(np.diff(index) <= 0):
        raise ValueError(f"frames must start at sample 0 with increasing indices, got {index}")
    held_slot, held_raw, T_held_pic = model_view
    if held_slot != held:
        raise ValueError(f"model_view is of {held_slot!r}, but the held object is {held!r}")
    if truth:
        robots = [_truth_mask(robot_ids, cfg.self_filter_px)] * (len(frames) + 1)
    else:
        sf = SelfFilter(config=SelfFilterConfig(cfg.self_filter_tolerance, cfg.self_filter_px))
        robots = [_urdf_mask(sf, j) for j in [*joints, model_view_joints]]
    views = [_see(raw, cfg, rng, robots[f], object_ids, slots)
             for f, (_, raw) in enumerate(frames)]
    F = len(views)
    held_view = _see(held_raw, cfg, rng, robots[-1], object_ids, slots)
    H = np.asarray(hand, dtype=np.float64)[index]
    others = [s for s in slots if s != held]

    # -- which segment is which object, and the models' frames ---------------------------------
    # T_base_model: each model's frame in base_link at its picture (frame 0 / the held one's)
    unsegmented: list[str] = []
    settings_extra: dict = {}
    if truth:
        held_centre = transform_points(np.asarray(T_held_pic, dtype=np.float64), transform_points(
            np.linalg.inv(true_poses[held][0]), centres[held][0]))
        # the held object stands alone in its picture: every segment within the naming
        # distance of its centre is it (a screwdriver's thin shaft fell into a DBSCAN cluster
        # of its own in 3 of push's 15 demos, and the nearest segment alone made a model
        # without the tip)
        named_pic = clusters_within(held_view.seg, held_centre, cfg.naming_distance)
        named0 = name_clusters(views[0].seg, {s: centres[s][0] for s in slots},
                               cfg.naming_distance)
        held_clusters = np.full(F, -1, np.int64)
        held_clusters[0] = named0[held]
    else:
        found = find_held([v.seg for v in views], [v.frame.points for v in views], H,
                          hand_distance=cfg.hand_distance, follow_distance=cfg.follow_distance,
                          min_points=cfg.segmentation.min_cluster_voxels)
        if found is None:
            raise PerceptionError(f"{held}: no segment near the hand in the first frame")
        held_clusters = found.clusters
        settings_extra["held_co_motion"] = found.co_motion
        centre = model_view_seed
        if centre is None:  # alone on the table: near the largest segment
            if held_view.seg.n_clusters == 0:
                raise PerceptionError(f"{held}: no segment in its model's picture")
            centre = held_view.seg.centroids[int(np.argmax(held_view.seg.sizes))]
        if np.shape(centre) == (2, 3):  # a box around it: every segment with points inside
            named_pic = clusters_in_box(held_view.seg, held_view.frame.points, centre)
            if not named_pic:
                raise PerceptionError(f"{held}: its box (model_view seed) holds no segment's "
                                      "point in its model's picture")
        else:
            named_pic = clusters_within(held_view.seg, centre, cfg.naming_distance)
        try:
            named0 = name_by_seeds(views[0].seg, views[0].frame.points, seeds,
                                   cfg.naming_distance, exclude=[int(held_clusters[0])])
        except ValueError as err:
            raise PerceptionError(f"first frame: {err}") from err
        named0[held] = int(held_clusters[0])

    sv_held = _extruded(held_view, named_pic, cfg, held)
    T_model = {held: np.asarray(T_held_pic, dtype=np.float64) if truth
               else segment_frame(sv_held.points, held_view.seg.plane)}
    svs: dict[str, SingleViewModel | None] = {held: sv_held}
    for s in others:
        try:
            svs[s] = _extruded(views[0], named0[s], cfg, s)
            T_model[s] = np.asarray(true_poses[s][0], np.float64) if truth \
                else segment_frame(svs[s].points, views[0].seg.plane)
        except PerceptionError:
            if fallback is None or s not in fallback or true_poses is None:
                raise
            unsegmented.append(s)
            svs[s] = None
            T_model[s] = np.asarray(true_poses[s][0], np.float64)  # the fused model's frame
    models: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for s in slots:
        if svs[s] is None:
            models[s] = tuple(np.asarray(a, dtype=np.float64) for a in fallback[s])
        else:
            models[s] = svs[s].in_frame(np.linalg.inv(T_model[s]))
    tracking = {s: TrackingModel(models[s][0], cfg.tracker) for s in slots}
    # the model frame in the object's true frame (scoring: identity with use_truth)
    T_object_model = {}
    if true_poses is not None:
        T_true_pic = None if T_held_pic is None else np.asarray(T_held_pic, np.float64)
        for s in slots:
            ref = T_true_pic if s == held else np.asarray(true_poses[s][0], np.float64)
            if ref is not None:
                T_object_model[s] = np.linalg.inv(ref) @ T_model[s]

    # -- the held object: its grasp, then with the hand ------------------------------------------
    held_lost = np.zeros(F, np.int64)
    if truth:
        cloud0 = views[0].seg.cluster_points(views[0].frame.points, named0[held]) \
            if named0[held] >= 0 else np.zeros((0, 3))
        grasped = np.asarray(true_poses[held][0], dtype=np.float64)
        if cfg.register_held:
            reg = register(tracking[held], cloud0, grasped)
            grasped = reg.pose
            held_lost[0] = int(reg.lost)
    else:
        in_hand = [transform_points(np.linalg.inv(H[f]),
                                    views[f].seg.cluster_points(views[f].frame.points, int(c)))
                   for f, c in enumerate(held_clusters) if c >= 0]
        up_hand = np.linalg.inv(H[0])[:3, :3] @ views[0].seg.plane[:3]
        pictures = [DepthView(v.frame.depth, v.frame.valid, v.exclude, v.frame.T_base_camera,
                              v.frame.intrinsics) for v in views]
        try:
            est = estimate_grasp(models[held][0], in_hand, up_hand, cfg.tracker,
                                 views=pictures if cfg.grasp_free_space else (), hands=H)
        except ValueError as err:
            raise PerceptionError(f"{held}: {err}") from err
        grasped = H[0] @ est.T_hand_model
        settings_extra["grasp_fit"] = {
            "fitness": est.fitness, "rmse": est.rmse, "upright": est.upright,
            "see_through": est.see_through, "consistency": est.consistency,
            "hypotheses": est.hypotheses, "by_free_space": est.by_free_space,
            "registered_see_through": est.registered_see_through}
    if held in T_object_model:
        mm, deg = pose_errors(grasped[None],
                              (np.asarray(true_poses[held][0]) @ T_object_model[held])[None])
        true_hand = np.asarray(true_poses[held][0]) @ T_object_model[held]
        # the symmetric error (ADD-S): a round object's grasp is known up to a turn
        p = models[held][0]
        adds = cKDTree(transform_points(true_hand, p)).query(transform_points(grasped, p))[0]
        tilt = np.degrees(np.arccos(np.clip(grasped[:3, 2] @ true_hand[:3, 2], -1.0, 1.0)))
        settings_extra["grasp_error"] = {"mm": float(mm[0]), "deg": float(deg[0]),
                                         "adds_mm": float(1000 * adds.mean()),
                                         "axis_deg": float(tilt)}
    held_frames = H @ np.linalg.inv(H[0]) @ grasped

    # -- segments per frame: the held object's explained points, the rest associated ----------
    model_points = {s: tracking[s].points for s in slots}
    clouds: dict[str, list[np.ndarray]] = {s: [] for s in slots}
    previous: dict[str, np.ndarray | None] = {s: None for s in others}
    stored_p, stored_f, stored_o = [], [], []
    for f, view in enumerate(views):
        labels = view.seg.labels
        on = labels >= 0
        pts = view.frame.points[on]
        lab = labels[on]
        posed = transform_points(held_frames[f], model_points[held])
        near = cKDTree(posed).query(pts, distance_upper_bound=cfg.explain_distance)[0] \
            <= cfg.explain_distance if len(pts) else np.zeros(0, bool)
        owner = np.full(len(pts), -1, dtype=np.int64)
        owner[near] = slots.index(held)
        clouds[held].append(pts[near])
        rest = ~near
        ids = [k for k in np.unique(lab[rest]) if np.sum(rest & (lab == k))
               >= cfg.segmentation.min_cluster_voxels]
        cents = np.array([pts[rest & (lab == k)].mean(axis=0) for k in ids]).reshape(-1, 3)
        if f == 0:
            assign = {s: named0[s] if named0[s] in ids else -1 for s in others}
        else:
            assign = {s: -1 for s in others}
            ref = [(s, previous[s]) for s in others if previous[s] is not None]
            if ref and len(ids):
                dist = np.linalg.norm(np.stack([c for _, c in ref])[:, None] - cents[None],
                                      axis=-1)
                rows, cols = linear_sum_assignment(dist)
                for r, c in zip(rows, cols, strict=True):
                    if dist[r, c] <= cfg.association_distance:
                        assign[ref[r][0]] = int(ids[c])
        for s in others:
            k = assign[s]
            mine = rest & (lab == k) if k >= 0 else np.zeros(len(pts), bool)
            clouds[s].append(pts[mine])
            owner[mine] = slots.index(s)
            if mine.any():
                previous[s] = pts[mine].mean(axis=0)
        for o in range(-1, len(slots)):
            sel = owner == o
            if sel.any():
                p, _ = voxel_downsample(pts[sel], cfg.voxel)
                stored_p.append(p)
                stored_f.append(np.full(len(p), f, np.int64))
                stored_o.append(np.full(len(p), o, np.int64))

    # -- tracking ------------------------------------------------------------------------------
    times = np.asarray(times, dtype=np.float64)
    out: dict[str, PerceivedObject] = {}
    for s in slots:
        if s == held:
            frame_poses, lost = held_frames, held_lost
            fitness = np.array([fit_quality(tracking[s], c, T)[0]
                                for c, T in zip(clouds[s], frame_poses, strict=True)])
            pose = interpolate_poses(times[index], frame_poses, times, H, np.asarray(hand))
        else:
            track = track_object(tracking[s], clouds[s], T_model[s])
            frame_poses, lost, fitness = track.poses, track.lost.astype(np.int64), track.fitness
            pose = interpolate_poses(times[index], frame_poses, times)
        p, n = models[s]
        sv = svs[s]
        kind = np.full(len(p), 3, np.int64) if sv is None else sv.kind.astype(np.int64)
        if sv is None:
            lost = np.ones(F, np.int64)
        if label_points is not None and s in T_object_model:
            gt = np.asarray(label_points(s, transform_points(T_object_model[s], p)),
                            dtype=np.int64)
        else:
            gt = np.full(len(p), -1, np.int64)
        out[s] = PerceivedObject(
            model_points=p, model_normals=n, model_gt_part=gt,
            model_kind=kind, pose=poses_to_xyzwxyz(pose),
            frame_pose=poses_to_xyzwxyz(frame_poses), lost=np.asarray(lost, np.int64),
            fitness=np.clip(np.asarray(fitness, np.float64), 0.0, 1.0),
            iou=np.array([v.iou[s] for v in views], dtype=np.float64),
            visible=np.array([v.visible[s] for v in views], dtype=np.int64))

    settings = {**cfg.as_dict(), "held_model_view": "the held object alone on the table",
                "held_model_iou": float(held_view.iou[held]), "unsegmented": unsegmented,
                "frames": int(F), **settings_extra,
                "model_frames": {s: np.asarray(T, np.float64).reshape(-1).tolist()
                                 for s, T in T_object_model.items()}}
    kinect = KinectFrames(
        frame_index=index,
        camera_pose=poses_to_xyzwxyz(np.stack([v.frame.T_base_camera for v in views])),
        table_plane=np.stack([v.seg.plane for v in views]),
        cloud_points=np.concatenate(stored_p) if stored_p else np.zeros((0, 3)),
        cloud_frame=np.concatenate(stored_f) if stored_f else np.zeros(0, np.int64),
        cloud_object=np.concatenate(stored_o) if stored_o else np.zeros(0, np.int64),
        settings=settings)
    return kinect, out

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
from skillprior.perception.kinect import KinectNoise, apply_noise
from skillprior.perception.segmentation import (
    SegmentationConfig,
    TableTopSegmentation,
    clusters_within,
    name_clusters,
    segment_table_top,
    segmentation_iou,
)
from skillprior.perception.single_view import ExtrusionConfig, SingleViewModel, extrude
from skillprior.perception.tracking import (
    TrackerConfig,
    TrackingModel,
    fit_quality,
    interpolate_poses,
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
    ``naming_distance``: a segment's centroid at most this far from the object's true centre
    is that object at the model's picture; ``association_distance``: the furthest a segment's
    centroid may move between two frames (1 s apart at 1 Hz) and stay the same object;
    ``explain_distance``: points this close to the held object's posed model are its (the
    tracker's inlier distance); ``voxel``: the stored clouds' spacing.
    """

    noise: KinectNoise = field(default_factory=KinectNoise)
    segmentation: SegmentationConfig = field(default_factory=SegmentationConfig)
    extrusion: ExtrusionConfig = field(default_factory=ExtrusionConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    self_filter_px: int = 2
    naming_distance: float = 0.1
    association_distance: float = 0.1
    explain_distance: float = 0.01
    voxel: float = 0.005
    register_held: bool = False

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class _View:
    """One picture after noise, self filter and segmentation."""

    frame: Frame  # noisy
    exclude: np.ndarray  # (H, W) bool
    seg: TableTopSegmentation
    iou: dict[str, float]
    visible: dict[str, int]


def _see(raw: Frame, cfg: PerceptionConfig, rng: np.random.Generator,
         robot_ids: Sequence[int], object_ids: Mapping[str, int]) -> _View:
    frame = apply_noise(raw, cfg.noise, rng)
    robot = np.isin(raw.segmentation, np.asarray(list(robot_ids), dtype=np.int64)) & raw.valid
    if cfg.self_filter_px > 0:
        robot = ndimage.binary_dilation(robot, structure=np.ones((3, 3), bool),
                                        iterations=cfg.self_filter_px)
    seg = segment_table_top(frame.points, frame.valid, cfg.segmentation, exclude=robot,
                            rng=np.random.default_rng(rng.integers(2**63)))
    score = segmentation_iou(seg.labels, frame.segmentation, object_ids, frame.valid)
    visible = {n: int(np.sum(frame.valid & (frame.segmentation == i)))
               for n, i in object_ids.items()}
    return _View(frame, robot, seg, score.iou, visible)


def _model(view: _View, clusters: int | Sequence[int], T_base_object: np.ndarray,
           cfg: PerceptionConfig, slot: str) -> tuple[SingleViewModel, np.ndarray, np.ndarray]:
    """The single-view model of ``slot`` from the union of ``clusters`` (one index or several;
    −1 / none: PerceptionError)."""
    clusters = [clusters] if isinstance(clusters, (int, np.integer)) else list(clusters)
    clusters = [int(c) for c in clusters if int(c) >= 0]
    if not clusters:
        raise PerceptionError(f"{slot}: no segment of it in its model's picture")
    points = np.concatenate([view.seg.cluster_points(view.frame.points, c) for c in clusters])
    try:
        sv = extrude(points, view.frame.camera_origin, view.seg.plane, cfg.extrusion)
    except ValueError as err:
        raise PerceptionError(f"{slot}: {err}") from err
    p, n = sv.in_frame(np.linalg.inv(T_base_object))
    return sv, p, n


def perceive_demo(
    frames: Sequence[tuple[int, Frame]],
    model_view: tuple[str, Frame, np.ndarray],
    *,
    times: np.ndarray,
    hand: np.ndarray,
    true_poses: Mapping[str, np.ndarray],
    centres: Mapping[str, np.ndarray],
    held: str,
    object_ids: Mapping[str, int],
    robot_ids: Sequence[int],
    label_points: Callable[[str, np.ndarray], np.ndarray],
    rng: np.random.Generator,
    config: PerceptionConfig | None = None,
    fallback: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> tuple[KinectFrames, dict[str, PerceivedObject]]:
    """What the robot perceives of one demonstration (see the module docstring).

    ``frames``: (sample index, rendered frame), indices increasing, the first one 0;
    ``model_view``: (slot, frame, T_base_object) the held object's picture on the table;
    ``times`` (T,) and ``hand`` (T, 4, 4): the samples' times and the hand's forward
    kinematics; ``true_poses``: slot → (T, 4, 4); ``centres``: slot → (T, 3) the true object
    centres (for naming the segments at the models' pictures); ``held``: the grasped slot (held
    throughout); ``object_ids``: slot → simulator id and ``robot_ids`` (scoring, self filter);
    ``label_points(slot, points (Q, 3) object frame) -> (Q,) int64``: ground-truth part labels
    for scoring; ``rng``: the noise's and RANSAC's randomness; ``fallback``: slot → (points,
    normals) in the object frame, the model used for an object that is not held and has no
    segment in the first frame (e.g. a spatula flatter than the segmentation's 1 cm
    ``min_height``): its points get ``model_kind`` 3, it is never tracked (every frame lost),
    and ``settings["unsegmented"]`` names it. Without one such an object raises
    :class:`PerceptionError`.
    """
    cfg = config or PerceptionConfig()
    slots = sorted(true_poses, key=lambda k: int(k[1:]) if k[1:].isdigit() else k)
    if held not in slots:
        raise ValueError(f"held {held!r} is not one of the objects {slots}")
    index = np.asarray([t for t, _ in frames], dtype=np.int64)
    if len(index) == 0 or index[0] != 0 or np.any(np.diff(index) <= 0):
        raise ValueError(f"frames must start at sample 0 with increasing indices, got {index}")
    views = [_see(raw, cfg, rng, robot_ids, object_ids) for _, raw in frames]
    F = len(views)

    # -- models --------------------------------------------------------------------------------
    held_slot, held_raw, T_held_pic = model_view
    if held_slot != held:
        raise ValueError(f"model_view is of {held_slot!r}, but the held object is {held!r}")
    held_view = _see(held_raw, cfg, rng, robot_ids, object_ids)
    T_held_pic = np.asarray(T_held_pic, dtype=np.float64)
    held_centre = transform_points(T_held_pic, transform_points(
        np.linalg.inv(true_poses[held][0]), centres[held][0]))
    # the held object stands alone in its picture: every segment within the naming distance
    # of its centre is it (a screwdriver's thin shaft fell into a DBSCAN cluster of its own in
    # 3 of push's 15 demos, and the nearest segment alone made a model without the tip)
    named_pic = clusters_within(held_view.seg, held_centre, cfg.naming_distance)
    named0 = name_clusters(views[0].seg, {s: centres[s][0] for s in slots},
                           cfg.naming_distance)
    models: dict[str, tuple[SingleViewModel, np.ndarray, np.ndarray]] = {
        held: _model(held_view, named_pic, T_held_pic, cfg, held)}
    unsegmented = []
    for s in slots:
        if s == held:
            continue
        try:
            models[s] = _model(views[0], named0[s], true_poses[s][0], cfg, s)
        except PerceptionError:
            if fallback is None or s not in fallback:
                raise
            unsegmented.append(s)
            p, n = (np.asarray(a, dtype=np.float64) for a in fallback[s])
            models[s] = (None, p, n)
    tracking = {s: TrackingModel(models[s][1], cfg.tracker) for s in slots}

    # -- the held object: registered at frame 0, then with the hand ---------------------------
    H = np.asarray(hand, dtype=np.float64)[index]
    cloud0 = views[0].seg.cluster_points(views[0].frame.points, named0[held]) \
        if named0[held] >= 0 else np.zeros((0, 3))
    grasped = np.asarray(true_poses[held][0], dtype=np.float64)
    held_lost = np.zeros(F, np.int64)
    if cfg.register_held:
        reg = register(tracking[held], cloud0, grasped)
        grasped = reg.pose
        held_lost[0] = int(reg.lost)
    held_frames = H @ np.linalg.inv(H[0]) @ grasped

    # -- segments per frame: the held object's explained points, the rest associated ----------
    model_points = {s: tracking[s].points for s in slots}
    clouds: dict[str, list[np.ndarray]] = {s: [] for s in slots}
    previous: dict[str, np.ndarray | None] = {s: None for s in slots if s != held}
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
        others = [s for s in slots if s != held]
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
            track = track_object(tracking[s], clouds[s], true_poses[s][0])
            frame_poses, lost, fitness = track.poses, track.lost.astype(np.int64), track.fitness
            pose = interpolate_poses(times[index], frame_poses, times)
        sv, p, n = models[s]
        kind = np.full(len(p), 3, np.int64) if sv is None else sv.kind.astype(np.int64)
        if sv is None:
            lost = np.ones(F, np.int64)
        out[s] = PerceivedObject(
            model_points=p, model_normals=n, model_gt_part=np.asarray(label_points(s, p),
                                                                      dtype=np.int64),
            model_kind=kind, pose=poses_to_xyzwxyz(pose),
            frame_pose=poses_to_xyzwxyz(frame_poses), lost=np.asarray(lost, np.int64),
            fitness=np.clip(np.asarray(fitness, np.float64), 0.0, 1.0),
            iou=np.array([v.iou[s] for v in views]),
            visible=np.array([v.visible[s] for v in views], dtype=np.int64))

    settings = {**cfg.as_dict(), "held_model_view": "the held object alone on the table",
                "held_model_iou": float(held_view.iou[held]), "unsegmented": unsegmented,
                "frames": int(F)}
    kinect = KinectFrames(
        frame_index=index,
        camera_pose=poses_to_xyzwxyz(np.stack([v.frame.T_base_camera for v in views])),
        table_plane=np.stack([v.seg.plane for v in views]),
        cloud_points=np.concatenate(stored_p) if stored_p else np.zeros((0, 3)),
        cloud_frame=np.concatenate(stored_f) if stored_f else np.zeros(0, np.int64),
        cloud_object=np.concatenate(stored_o) if stored_o else np.zeros(0, np.int64),
        settings=settings)
    return kinect, out

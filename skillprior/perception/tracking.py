"""Tracking a moved object's pose through a demonstration's segmented head-Kinect clouds.

    model = TrackingModel(points)                      # (P, 3) in the model's own frame
    track = track_object(model, clouds, T0)            # clouds: F × (Q_f, 3) in base_link
    track = track_object(model, clouds, T0, hand=H, attached=held)   # a grasped object
    tracks = track_objects(models, initial, F, clouds_at, hand=H, attached={"o1": held})
    track.poses (F, 4, 4), track.lost (F,), track.fitness (F,), track.rmse (F,)
    mm, deg = pose_errors(track.poses, true_poses)     # (F,) each
    summary = error_summary(mm, deg)                   # medians and 95th percentiles

Each frame's cloud (the object's segment, in ``base_link``) is registered to the model by
small_gicp's GICP (both clouds' local covariances; :class:`TrackerConfig`), seeded from the
previous frame's estimate. For a grasped object (``attached[f]``: held from frame f − 1 to f)
the seed moves with the hand's forward kinematics, ``H_f H_{f-1}⁻¹ T_{f-1}``, as the paper
assumed grasped objects do. Registration runs coarse to fine (``schedule``: the correspondence
distances, metres).

The check: after registration, ``fitness`` is the share of the frame's points within
``inlier_distance`` of the model (mapped by the estimate), ``rmse`` the RMS distance of those
inliers. A frame is **lost** when its cloud has fewer than ``min_points`` points, or fitness is
below ``min_fitness``, or rmse above ``max_rmse``, or (a held object) the registration moved
the pose more than ``max_correction`` away from the hand's prediction. A lost frame's pose is
the seed (the previous estimate, carried by the hand if held), and the next frame is seeded
from it; the pose of a lost frame is reported, flagged, never silently used as a measurement.

Poses are 4×4 float64 ``T_base_model`` matrices: the model frame's pose in ``base_link``. The
errors compare them with the true poses of the same frame (:func:`pose_errors`); when the model
was built in the object's frame (the single-view model of the first frame, mapped by the
object's pose then), the true poses are the object's.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation, Slerp

REGISTRATION_TYPES = ("GICP", "PLANE_ICP", "ICP")


@dataclass(frozen=True)
class TrackerConfig:
    """Registration and the lost-track check (lengths in metres).

    ``voxel``: both clouds are downsampled to it (the models' own voxel, 5 mm);
    ``neighbours``: points per local covariance / normal; ``schedule``: maximum correspondence
    distance of each registration pass, coarse to fine; ``iterations`` per pass;
    ``inlier_distance``: a frame point within it of the model is explained by the model (two
    voxels: the model's points are a voxel apart and the Kinect's depth noise at 1 m is a few
    mm); ``min_fitness``: share of the frame's points that must be explained (an extruded
    single-view model misses some of what a later view shows); ``max_rmse``: of the inliers;
    ``min_points``: fewer points in a frame's cloud is no measurement; ``max_correction``
    (metres, degrees): for a held object, a registration that moves the pose further than this
    from the hand's prediction is rejected (a rigid grasp does not slip by centimetres between
    frames, but a partial model can slide along a fuller cloud and still explain most of it).
    """

    registration: str = "GICP"
    voxel: float = 0.005
    neighbours: int = 10
    schedule: tuple[float, ...] = (0.05, 0.02, 0.01)
    iterations: int = 30
    inlier_distance: float = 0.01
    min_fitness: float = 0.7
    max_rmse: float = 0.006
    min_points: int = 30
    max_correction: tuple[float, float] = (0.02, 10.0)

    def __post_init__(self) -> None:
        if self.registration not in REGISTRATION_TYPES:
            raise ValueError(f"registration: expected one of {REGISTRATION_TYPES}, "
                             f"got {self.registration!r}")
        for name in ("voxel", "inlier_distance", "max_rmse"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if not self.schedule or any(not d > 0 for d in self.schedule):
            raise ValueError(f"schedule: positive correspondence distances, got {self.schedule}")
        if not 0 <= self.min_fitness <= 1:
            raise ValueError(f"min_fitness must be in [0, 1], got {self.min_fitness}")
        if self.neighbours < 5 or self.iterations < 1 or self.min_points < 3:
            raise ValueError("neighbours >= 5, iterations >= 1 and min_points >= 3 are needed")


@dataclass(frozen=True)
class Registration:
    """One frame registered to the model: ``pose`` (4, 4) ``T_base_model``; ``fitness`` in
    [0, 1]; ``rmse`` (m, NaN without inliers); ``n_points`` of the frame's cloud; ``lost``."""

    pose: np.ndarray
    fitness: float
    rmse: float
    n_points: int
    lost: bool


@dataclass(frozen=True)
class Track:
    """An object tracked over F frames.

    ``poses`` (F, 4, 4) ``T_base_model`` (a lost frame holds its seed); ``lost`` (F,) bool;
    ``fitness`` (F,), ``rmse`` (F,) (NaN where no inliers), ``n_points`` (F,) int;
    ``seeded`` (F,) bool: the frame's pose is the given initial pose (frame 0 without
    ``register_first``).
    """

    poses: np.ndarray
    lost: np.ndarray
    fitness: np.ndarray
    rmse: np.ndarray
    n_points: np.ndarray
    seeded: np.ndarray

    def __len__(self) -> int:
        return len(self.poses)

    @property
    def lost_fraction(self) -> float:
        return float(np.mean(self.lost)) if len(self.lost) else 0.0


class TrackingModel:
    """An object model prepared for registration: its points (P, 3) in the model frame,
    downsampled to ``config.voxel``, with local covariances and a k-d tree."""

    def __init__(self, points: np.ndarray, config: TrackerConfig | None = None) -> None:
        import small_gicp

        self.config = config or TrackerConfig()
        points = _as_points(points, "model points")
        if len(points) < self.config.min_points:
            raise ValueError(f"model points: need at least {self.config.min_points}, "
                             f"got {len(points)}")
        self.cloud, self.tree = small_gicp.preprocess_points(
            points, downsampling_resolution=self.config.voxel,
            num_neighbors=self.config.neighbours)
        self.points = np.asarray(self.cloud.points())[:, :3].copy()
        self._kdtree = cKDTree(self.points)

    def __len__(self) -> int:
        return len(self.points)

    def distances(self, points_model: np.ndarray) -> np.ndarray:
        """(Q,) distance of each point (model frame) to the nearest model point."""
        return self._kdtree.query(points_model)[0]


def register(model: TrackingModel, cloud: np.ndarray, seed: np.ndarray,
             held: bool = False) -> Registration:
    """Register one frame's cloud (Q, 3, ``base_link``) to ``model`` from the pose ``seed``
    (4, 4 ``T_base_model``); see the module docstring for the check. ``held``: the seed is the
    hand's prediction, and a correction beyond ``config.max_correction`` counts as lost."""
    import small_gicp

    cfg = model.config
    cloud = _as_points(cloud, "cloud")
    seed = _as_pose(seed, "seed")
    if len(cloud) < cfg.min_points:
        return Registration(seed.copy(), 0.0, float("nan"), len(cloud), True)
    source, _ = small_gicp.preprocess_points(cloud, downsampling_resolution=cfg.voxel,
                                             num_neighbors=cfg.neighbours)
    if source.size() < cfg.min_points:
        return Registration(seed.copy(), 0.0, float("nan"), len(cloud), True)
    T_model_base = np.linalg.inv(seed)
    for distance in cfg.schedule:
        result = small_gicp.align(model.cloud, source, model.tree, T_model_base,
                                  registration_type=cfg.registration,
                                  max_correspondence_distance=distance,
                                  max_iterations=cfg.iterations)
        T_model_base = np.asarray(result.T_target_source, dtype=np.float64)
    pose = np.linalg.inv(T_model_base)
    fitness, rmse = fit_quality(model, cloud, pose)
    lost = not (fitness >= cfg.min_fitness and rmse <= cfg.max_rmse)
    if held and not lost:
        mm, deg = pose_errors(pose[None], seed[None])
        lost = bool(mm[0] > 1000 * cfg.max_correction[0] or deg[0] > cfg.max_correction[1])
    return Registration(pose if not lost else seed.copy(), fitness, rmse, len(cloud), lost)


def fit_quality(model: TrackingModel, cloud: np.ndarray, pose: np.ndarray) -> tuple[float, float]:
    """(fitness, rmse) of ``cloud`` (Q, 3, ``base_link``) against ``model`` at ``pose``: the
    share of the cloud's points within ``inlier_distance`` of the model, and their RMS
    distance (NaN when none is)."""
    cloud = _as_points(cloud, "cloud")
    if len(cloud) == 0:
        return 0.0, float("nan")
    inv = np.linalg.inv(_as_pose(pose, "pose"))
    d = model.distances(cloud @ inv[:3, :3].T + inv[:3, 3])
    inlier = d <= model.config.inlier_distance
    fitness = float(np.mean(inlier))
    rmse = float(np.sqrt(np.mean(d[inlier] ** 2))) if inlier.any() else float("nan")
    return fitness, rmse


def track_object(model: TrackingModel, clouds: Sequence[np.ndarray], initial_pose: np.ndarray,
                 *, hand: np.ndarray | None = None, attached: np.ndarray | None = None,
                 register_first: bool = False) -> Track:
    """Track ``model`` through F frames' clouds (each (Q_f, 3) in ``base_link``, Q_f may be 0).

    ``initial_pose`` (4, 4): ``T_base_model`` at frame 0 (kept as frame 0's pose unless
    ``register_first``: then frame 0 is registered from it too). ``hand`` (F, 4, 4): the
    hand's pose (forward kinematics) at each frame; ``attached`` (F,) bool: the object is held
    from frame f − 1 to f (moves with the hand; needs ``hand``). Default: never held.
    """
    n = len(clouds)
    if n == 0:
        raise ValueError("clouds: need at least one frame")
    pose = _as_pose(initial_pose, "initial_pose")
    if attached is None:
        attached = np.zeros(n, bool)
    attached = np.asarray(attached, bool)
    if attached.shape != (n,):
        raise ValueError(f"attached must have shape ({n},), got {attached.shape}")
    if attached.any():
        if hand is None:
            raise ValueError("attached frames need the hand's poses (hand=(F, 4, 4))")
        hand = np.asarray(hand, np.float64)
        if hand.shape != (n, 4, 4) or not np.all(np.isfinite(hand)):
            raise ValueError(f"hand must be finite with shape ({n}, 4, 4), got {hand.shape}")
    poses = np.empty((n, 4, 4))
    lost = np.zeros(n, bool)
    fitness = np.zeros(n)
    rmse = np.full(n, np.nan)
    n_points = np.zeros(n, np.int64)
    seeded = np.zeros(n, bool)
    for f in range(n):
        if f > 0:
            seed = poses[f - 1]
            if attached[f]:
                seed = hand[f] @ np.linalg.inv(hand[f - 1]) @ seed
        else:
            seed = pose
        if f == 0 and not register_first:
            fitness[0], rmse[0] = fit_quality(model, clouds[0], seed)
            n_points[0] = len(clouds[0])
            poses[0], seeded[0] = seed, True
            continue
        reg = register(model, clouds[f], seed, held=bool(attached[f]))
        poses[f], lost[f], fitness[f], rmse[f], n_points[f] = (reg.pose, reg.lost, reg.fitness,
                                                               reg.rmse, reg.n_points)
    return Track(poses, lost, fitness, rmse, n_points, seeded)


CloudsAt = Callable[[int, Mapping[str, np.ndarray]], Mapping[str, np.ndarray]]
"""``clouds_at(f, seeds)``: frame f's segmented cloud (Q, 3, ``base_link``) per object, given
each object's predicted pose ``seeds[name]`` (4, 4) (to tell the segments apart: the segment
nearest an object's prediction is its). An object missing from the answer has no cloud."""


def track_objects(models: Mapping[str, TrackingModel], initial: Mapping[str, np.ndarray],
                  n_frames: int, clouds_at: CloudsAt, *, hand: np.ndarray | None = None,
                  attached: Mapping[str, np.ndarray] | None = None) -> dict[str, Track]:
    """Track several objects through ``n_frames`` frames at once, frame by frame.

    ``models`` and ``initial`` (4, 4 at frame 0) per object name; ``clouds_at`` gives each
    frame's segments once the objects' seeds are predicted (frame 0 with the initial poses);
    ``hand`` (F, 4, 4) and ``attached`` (name → (F,) bool) as in :func:`track_object`.
    Returns name → :class:`Track` (frame 0 holds the initial pose).
    """
    names = list(models)
    if set(initial) != set(names):
        raise ValueError(f"initial poses for {sorted(initial)}, models for {sorted(names)}")
    attached = {n: np.asarray((attached or {}).get(n, np.zeros(n_frames, bool)), bool)
                for n in names}
    for n, a in attached.items():
        if a.shape != (n_frames,):
            raise ValueError(f"attached[{n!r}] must have shape ({n_frames},), got {a.shape}")
    if any(a.any() for a in attached.values()):
        if hand is None:
            raise ValueError("attached frames need the hand's poses (hand=(F, 4, 4))")
        hand = np.asarray(hand, np.float64)
        if hand.shape != (n_frames, 4, 4) or not np.all(np.isfinite(hand)):
            raise ValueError(f"hand must be finite with shape ({n_frames}, 4, 4), "
                             f"got {hand.shape}")
    poses = {n: np.empty((n_frames, 4, 4)) for n in names}
    stats = {n: {"lost": np.zeros(n_frames, bool), "fitness": np.zeros(n_frames),
                 "rmse": np.full(n_frames, np.nan), "n_points": np.zeros(n_frames, np.int64)}
             for n in names}
    for f in range(n_frames):
        seeds = {}
        for n in names:
            if f == 0:
                seeds[n] = _as_pose(initial[n], f"initial[{n!r}]")
            elif attached[n][f]:
                seeds[n] = hand[f] @ np.linalg.inv(hand[f - 1]) @ poses[n][f - 1]
            else:
                seeds[n] = poses[n][f - 1]
        clouds = clouds_at(f, seeds)
        for n in names:
            cloud = _as_points(clouds.get(n, np.zeros((0, 3))), f"frame {f}, {n}")
            s = stats[n]
            if f == 0:
                poses[n][0] = seeds[n]
                s["fitness"][0], s["rmse"][0] = fit_quality(models[n], cloud, seeds[n])
                s["n_points"][0] = len(cloud)
                continue
            reg = register(models[n], cloud, seeds[n], held=bool(attached[n][f]))
            poses[n][f] = reg.pose
            s["lost"][f], s["fitness"][f], s["rmse"][f], s["n_points"][f] = (
                reg.lost, reg.fitness, reg.rmse, reg.n_points)
    seeded = np.arange(n_frames) == 0
    return {n: Track(poses[n], seeded=seeded, **stats[n]) for n in names}


def pose_errors(estimated: np.ndarray, true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation error (mm) and rotation error (degrees: the angle of R_est⁻¹ R_true) of
    (F, 4, 4) estimated against (F, 4, 4) true poses of the same frame; (F,) each."""
    est, ref = _as_poses(estimated, "estimated"), _as_poses(true, "true")
    if est.shape != ref.shape:
        raise ValueError(f"estimated {est.shape} and true {ref.shape} poses differ in shape")
    mm = 1000.0 * np.linalg.norm(est[:, :3, 3] - ref[:, :3, 3], axis=1)
    rel = np.einsum("fji,fjk->fik", est[:, :3, :3], ref[:, :3, :3])
    deg = np.degrees(Rotation.from_matrix(rel).magnitude()) if len(rel) else np.zeros(0)
    return mm, deg


def error_summary(mm: np.ndarray, deg: np.ndarray, lost: np.ndarray | None = None) -> dict:
    """Median and 95th percentile of the errors (``tracking_error_mm``, ``..._mm_p95``,
    ``tracking_error_deg``, ``..._deg_p95``), the number of ``frames`` and the share of them
    ``lost`` (``lost_fraction``; 0 when ``lost`` is not given); None where there is no frame."""
    mm, deg = np.asarray(mm, float).ravel(), np.asarray(deg, float).ravel()
    if mm.shape != deg.shape:
        raise ValueError(f"mm {mm.shape} and deg {deg.shape} differ in shape")
    lost = np.zeros(mm.shape, bool) if lost is None else np.asarray(lost, bool).ravel()

    def stat(x, q):
        return float(np.percentile(x, q)) if len(x) else None

    return {"tracking_error_mm": stat(mm, 50), "tracking_error_mm_p95": stat(mm, 95),
            "tracking_error_deg": stat(deg, 50), "tracking_error_deg_p95": stat(deg, 95),
            "frames": len(mm), "lost_fraction": float(np.mean(lost)) if len(lost) else 0.0}


def interpolate_poses(frame_times: np.ndarray, poses: np.ndarray, times: np.ndarray,
                      hand_at_frames: np.ndarray | None = None,
                      hand: np.ndarray | None = None) -> np.ndarray:
    """(T, 4, 4) poses at ``times`` (T,) from poses (F, 4, 4) at ``frame_times`` (F,,
    increasing): positions linearly, rotations by slerp, held constant outside the frames.

    With ``hand_at_frames`` (F, 4, 4) and ``hand`` (T, 4, 4) (the hand's pose at the frames and
    at ``times``) the interpolation is in the hand's frame and composed with ``hand``: a held
    object then follows the hand's motion between frames.
    """
    ft = np.asarray(frame_times, np.float64).ravel()
    t = np.asarray(times, np.float64).ravel()
    P = _as_poses(poses, "poses")
    if len(ft) != len(P) or len(ft) == 0 or np.any(np.diff(ft) <= 0):
        raise ValueError("frame_times: increasing, one per pose")
    relative = hand_at_frames is not None
    if relative != (hand is not None):
        raise ValueError("give both hand_at_frames and hand, or neither")
    if relative:
        Hf, H = _as_poses(hand_at_frames, "hand_at_frames"), _as_poses(hand, "hand")
        if len(Hf) != len(ft) or len(H) != len(t):
            raise ValueError("hand_at_frames has one pose per frame, hand one per time")
        P = np.linalg.inv(Hf) @ P
    tc = np.clip(t, ft[0], ft[-1])
    out = np.tile(np.eye(4), (len(t), 1, 1))
    for i in range(3):
        out[:, i, 3] = np.interp(tc, ft, P[:, i, 3])
    if len(ft) == 1:
        out[:, :3, :3] = P[0, :3, :3]
    else:
        out[:, :3, :3] = Slerp(ft, Rotation.from_matrix(P[:, :3, :3]))(tc).as_matrix()
    return H @ out if relative else out


def _as_points(x, name: str) -> np.ndarray:
    a = np.asarray(x, np.float64)
    if a.size == 0:
        return a.reshape(0, 3)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (P, 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} has non-finite values")
    return a


def _as_pose(x, name: str) -> np.ndarray:
    a = np.asarray(x, np.float64)
    if a.shape != (4, 4) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite (4, 4) pose, got shape {a.shape}")
    return a


def _as_poses(x, name: str) -> np.ndarray:
    a = np.asarray(x, np.float64)
    if a.ndim != 3 or a.shape[1:] != (4, 4) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (F, 4, 4) poses, got shape {a.shape}")
    return a

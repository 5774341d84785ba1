"""Rendering back end and point-cloud helpers for the simulated head Kinect.

This module knows nothing about the PR2 or the table; :mod:`skillprior.sim.world.scene` builds the
scene and calls it. It holds

- the renderer check: :func:`create_render_system` makes SAPIEN's Vulkan render system and turns
  "no device" into a :class:`RendererUnavailableError` that says how to fix it (CPU machines need
  Mesa ≥ 24.3's lavapipe, installed by ``scripts/setup_system.sh``);
- :func:`frame_from_camera`: one rendered picture turned into a
  :class:`~skillprior.data.frames.Frame` (numpy arrays in the robot's ``base_link`` frame; the
  camera is a :class:`~skillprior.data.frames.KinectSpec`);
- :func:`fuse_object_views`: an object's cloud model in its own frame from one or more views
  (with :mod:`skillprior.point_clouds`' voxel downsampling and normals);
- :func:`save_scene_png`, a picture for a person: colour image and depth cloud side by side.

Frames and conventions (see also :mod:`skillprior.sim.world.scene`):

- ``base``: the PR2's ``base_link`` (x forward, y left, z up; metres). The scene puts SAPIEN's world
  origin at ``base_link``; all clouds are returned in this frame.
- ``camera``: the Kinect's optical frame in the OpenCV convention (x right, y down, z along the
  viewing direction). ``Frame.T_base_camera`` maps camera coordinates to ``base``.
- ``object``: the coordinates of an object's mesh; its pose ``T_base_object`` maps them to ``base``.

Poses are 4×4 homogeneous matrices (float64) in this module.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skillprior.data.frames import Frame, KinectSpec
from skillprior.geometry import transform_points
from skillprior.point_clouds import estimate_normals, voxel_downsample

SETUP_HINT = (
    "SAPIEN found no Vulkan rendering device. On a machine without a GPU, SAPIEN renders through "
    "Mesa's lavapipe, which needs Mesa >= 24.3 (Debian 12 ships 22.3): run "
    "`scripts/setup_system.sh` (as root or with sudo; on Debian 12 it installs mesa-vulkan-drivers "
    "and libvulkan1 from bookworm-backports), or install Mesa >= 24.3 with its Vulkan drivers "
    "(lavapipe) and libvulkan1 by other means."
)

_GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])
"""OpenGL camera axes (x right, y up, looking along −z) → OpenCV (x right, y down, z forward)."""


class RendererUnavailableError(RuntimeError):
    """SAPIEN could not create its render system (no usable Vulkan device)."""


def ensure_xdg_runtime_dir() -> str:
    """Set ``XDG_RUNTIME_DIR`` if unset (Vulkan loaders and Mesa warn or fail without it)."""
    current = os.environ.get("XDG_RUNTIME_DIR")
    if current and Path(current).is_dir():
        return current
    path = Path(tempfile.gettempdir()) / f"xdg-runtime-{os.getuid()}"
    path.mkdir(mode=0o700, exist_ok=True)
    os.environ["XDG_RUNTIME_DIR"] = str(path)
    return str(path)


def create_render_system(device: str | None = None):
    """SAPIEN's render system, or :class:`RendererUnavailableError` with the fix in its message.

    ``device`` is passed to ``sapien.render.RenderSystem`` (``None``: SAPIEN's choice, which is a
    GPU when one is usable and lavapipe otherwise).
    """
    ensure_xdg_runtime_dir()
    import sapien

    with warnings.catch_warnings():
        # SAPIEN warns when it falls back to its own libvulkan; the error below says what to do.
        warnings.filterwarnings("ignore", message=".*libvulkan.*")
        try:
            if device is None:
                return sapien.render.RenderSystem()
            return sapien.render.RenderSystem(device)
        except RuntimeError as error:
            raise RendererUnavailableError(f"{SETUP_HINT} (SAPIEN said: {error})") from error


def renderer_available() -> bool:
    """Whether :func:`create_render_system` succeeds on this machine."""
    try:
        create_render_system()
    except RendererUnavailableError:
        return False
    return True


def frame_from_camera(camera, T_base_world: np.ndarray, spec: KinectSpec,
                      color: bool = True, points_of: Sequence[int] | None = None) -> Frame:
    """Read the pictures of a SAPIEN camera that has taken its picture into a :class:`Frame`.

    ``T_base_world`` maps SAPIEN world coordinates to ``base`` (identity in our scene);
    ``color``: read the colour picture too (else ``Frame.color`` is None); ``points_of``: the
    ``per_scene_id`` s whose pixels get their points (the others stay 0; None: every valid
    pixel): the points of those pixels are the same bit for bit, mapping a few thousand
    pixels instead of 307 200 (a picture for its depth or one object's cloud).
    """
    position = np.asarray(camera.get_picture("Position"), dtype=np.float64)  # (H, W, 4), GL camera
    seg = np.asarray(camera.get_picture("Segmentation"))  # (H, W, 4) uint32
    segmentation = seg[..., 1].astype(np.int64)
    T_world_gl = np.asarray(camera.get_model_matrix(), dtype=np.float64)
    T_base_gl = T_base_world @ T_world_gl
    depth = -position[..., 2]
    hit = position[..., 3] < 1.0  # the fourth channel is the depth-buffer value; 1 = nothing drawn
    valid = hit & (depth >= spec.min_range) & (depth <= spec.max_range)
    if points_of is None:
        points = position[..., :3] @ T_base_gl[:3, :3].T + T_base_gl[:3, 3]
        points[~valid] = 0.0
    else:
        points = np.zeros((*position.shape[:2], 3))
        sel = valid & np.isin(segmentation, np.asarray(list(points_of), dtype=np.int64))
        points[sel] = position[sel][:, :3] @ T_base_gl[:3, :3].T + T_base_gl[:3, 3]
    depth = np.where(valid, depth, 0.0)
    rgb = None
    if color:
        rgba = np.asarray(camera.get_picture("Color"))  # (H, W, 4) float32 in [0, 1]
        rgb = np.clip(np.rint(rgba[..., :3] * 255.0), 0, 255).astype(np.uint8)
    return Frame(
        color=rgb,
        points=points,
        depth=depth,
        valid=valid,
        segmentation=segmentation,
        T_base_camera=T_base_gl @ _GL_TO_CV,
        intrinsics=np.asarray(camera.get_intrinsic_matrix(), dtype=np.float64),
    )


# ---------------------------------------------------------------------------------------------
# Point-cloud helpers
# ---------------------------------------------------------------------------------------------




@dataclass(frozen=True)
class ObjectView:
    """An object's segmented cloud from one picture, with what is needed to fuse it.

    ``points``: (P, 3) in ``base``; ``T_base_object``: (4, 4) the object's pose when the picture
    was taken; ``camera_origin``: (3,) the camera centre in ``base``.
    """

    points: np.ndarray
    T_base_object: np.ndarray
    camera_origin: np.ndarray


@dataclass(frozen=True)
class ObjectCloud:
    """An object's point-cloud model in its own frame: ``points`` (P, 3), unit ``normals`` (P, 3).

    Normals point out of the surface, towards the camera(s) that saw it.
    """

    points: np.ndarray
    normals: np.ndarray
    voxel: float = field(default=0.0)

    def __len__(self) -> int:
        return len(self.points)


def fuse_object_views(
    views: Sequence[ObjectView], voxel: float = 0.005, k: int = 16
) -> ObjectCloud:
    """Fuse one or more views of an object into its point-cloud model, in the object's frame.

    Each view's cloud is mapped into the object frame (``T_base_object⁻¹``) and given normals
    oriented towards that view's camera. The union is voxel-downsampled (``voxel`` metres), and the
    normals are re-estimated on the fused cloud (neighbourhoods now span the views) with the sign
    of the averaged per-view normals.
    """
    parts_p, parts_n = [], []
    for view in views:
        if len(view.points) < 3:
            continue
        T_obj_base = np.linalg.inv(view.T_base_object)
        p = transform_points(T_obj_base, view.points)
        eye = transform_points(T_obj_base, np.asarray(view.camera_origin, dtype=np.float64))
        parts_p.append(p)
        parts_n.append(estimate_normals(p, k=k, viewpoint=eye))
    if not parts_p:
        raise ValueError("no view has at least 3 points of the object")
    points, normals = voxel_downsample(np.concatenate(parts_p), voxel, np.concatenate(parts_n))
    if len(points) >= 3:
        normals = estimate_normals(points, k=k, reference=normals)
    return ObjectCloud(points=points, normals=normals, voxel=voxel)


# ---------------------------------------------------------------------------------------------
# A picture for a person
# ---------------------------------------------------------------------------------------------

_OBJECT_COLOURS = np.array(
    [[0.89, 0.10, 0.11], [0.22, 0.49, 0.72], [0.30, 0.69, 0.29], [0.60, 0.31, 0.64]]
)


def save_scene_png(
    path: str | Path,
    frame: Frame,
    object_ids: dict[str, int | Sequence[int]] | None = None,
    *,
    object_colors: dict[str, Sequence[float]] | None = None,
    bounds: tuple[Sequence[float], Sequence[float]] | None = None,
    max_points: int = 40_000,
    title: str | None = None,
    seed: int = 0,
) -> Path:
    """Write a PNG: the colour image beside the depth cloud (in ``base``, metres).

    The cloud is cropped to ``bounds`` ((3,) low and (3,) high corner in ``base``; ``None``: all
    valid points), subsampled to ``max_points`` (seeded) and drawn grey-shaded by height, with each
    entry of ``object_ids`` (name → one ``per_scene_id`` or several) in its colour
    (``object_colors``: name → RGB(A) in [0, 1]; default a fixed palette), seen from behind the
    robot's left. Returns the path written.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    object_ids = object_ids or {}
    rng = np.random.default_rng(seed)

    pts = frame.points[frame.valid]
    seg = frame.segmentation[frame.valid]
    if bounds is not None:
        inside = np.all((pts >= np.asarray(bounds[0])) & (pts <= np.asarray(bounds[1])), axis=1)
        pts, seg = pts[inside], seg[inside]
    if frame.color is None:
        raise ValueError("save_scene_png: the frame was taken without its colour picture "
                         "(render it with color=True)")
    if len(pts) > max_points:
        keep = rng.choice(len(pts), size=max_points, replace=False)
        pts, seg = pts[keep], seg[keep]
    z = pts[:, 2]
    shade = (z - z.min()) / max(np.ptp(z), 1e-9) if len(z) else z
    colours = np.repeat((0.3 + 0.4 * shade)[:, None], 3, axis=1)
    names = sorted(object_ids)
    palette = {
        name: np.asarray((object_colors or {}).get(name, _OBJECT_COLOURS[i % 4]), float)[:3]
        for i, name in enumerate(names)
    }
    for name in names:
        colours[np.isin(seg, np.atleast_1d(object_ids[name]))] = palette[name]

    fig = plt.figure(figsize=(13, 5), dpi=100)
    ax_img = fig.add_subplot(1, 2, 1)
    ax_img.imshow(frame.color)
    ax_img.set_title("head Kinect, colour")
    ax_img.axis("off")

    ax = fig.add_subplot(1, 2, 2, projection="3d")
    ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], c=colours, s=0.3, depthshade=False, linewidths=0)
    for name in names:
        ax.scatter([], [], [], color=palette[name], label=name)
    if object_ids:
        ax.legend(loc="upper left", fontsize=8)
    if len(pts):
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(np.maximum(hi - lo, 1e-3))  # equal scale on the three axes
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.view_init(elev=30, azim=135)  # from behind the robot, on its left
    ax.set_title("depth cloud in base_link")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path

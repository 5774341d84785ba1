"""What the head Kinect sees: its specification, one picture, and the pictures of one demo.

- :class:`KinectSpec` (640×480, 58° horizontal field of view, valid depth range);
- :class:`Frame`, one picture as numpy arrays in the robot's ``base_link`` frame (the simulator
  renders them, :func:`skillprior.sim.world.render.frame_from_camera`; perception reads them);
- :class:`DemoFrames`, the noise-free pictures of one demonstration with what perceiving them
  needs (the hand's forward kinematics) and what scoring them needs (the true poses, ids and
  part labels).

Frames: ``base`` is the PR2's ``base_link`` (x forward, y left, z up; metres); ``camera`` the
Kinect's optical frame in the OpenCV convention (x right, y down, z along the viewing
direction); ``object`` the coordinates of an object's mesh. Poses are 4×4 float64 matrices.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class KinectSpec:
    """The simulated head Kinect: image size, field of view, clipping and valid depth range.

    The real sensor has 640×480 pixels and about 58° × 45° field of view; pixels are square, so
    the vertical field of view follows from the horizontal one. Depth outside
    [``min_range``, ``max_range``] (metres along the optical axis) counts as no return, as on the
    real sensor. ``mount_xyz`` is the camera's offset from ``head_plate_frame`` (the URDF has no
    Kinect link; the real sensor sat on top of the head plate), in that frame's axes.
    """

    width: int = 640
    height: int = 480
    fovx_deg: float = 58.0
    near: float = 0.05
    far: float = 10.0
    min_range: float = 0.3
    max_range: float = 5.0
    mount_xyz: tuple[float, float, float] = (0.0, 0.0, 0.05)

    @property
    def fovy(self) -> float:
        """Vertical field of view in radians (square pixels)."""
        half = np.tan(np.deg2rad(self.fovx_deg) / 2) * self.height / self.width
        return float(2 * np.arctan(half))

    @property
    def intrinsics(self) -> np.ndarray:
        """(3, 3) pinhole matrix K (OpenCV convention, principal point at the image centre)."""
        f = (self.width / 2) / np.tan(np.deg2rad(self.fovx_deg) / 2)
        return np.array([[f, 0, self.width / 2], [0, f, self.height / 2], [0, 0, 1.0]])


@dataclass(frozen=True)
class Frame:
    """One head-camera picture as numpy arrays (H = height, W = width of the image).

    - ``color``: (H, W, 3) uint8 RGB, or None when the picture was taken without it (the
      head Kinect's depth pictures: reading the colour costs a third of a frame's read-back).
    - ``points``: (H, W, 3) float64, the surface point seen by each pixel in ``base`` (zeros where
      ``valid`` is false, and outside the entities asked for when the picture was taken for
      some entities' points only).
    - ``depth``: (H, W) float64 metres along the optical axis (0 where not valid).
    - ``valid``: (H, W) bool, the pixel has a depth return within the sensor's range.
    - ``segmentation``: (H, W) int64, the SAPIEN ``per_scene_id`` of the entity seen (0: none).
    - ``T_base_camera``: (4, 4) camera optical frame (OpenCV axes) → ``base``.
    - ``intrinsics``: (3, 3) K.
    """

    color: np.ndarray | None
    points: np.ndarray
    depth: np.ndarray
    valid: np.ndarray
    segmentation: np.ndarray
    T_base_camera: np.ndarray
    intrinsics: np.ndarray

    @property
    def camera_origin(self) -> np.ndarray:
        """(3,) the camera's optical centre in ``base``."""
        return self.T_base_camera[:3, 3].copy()

    def mask(self, ids: int | Sequence[int]) -> np.ndarray:
        """(H, W) bool: valid pixels that see one of the entities with these ``per_scene_id``."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        return self.valid & np.isin(self.segmentation, ids)

    def cloud(self, ids: int | Sequence[int] | None = None) -> np.ndarray:
        """(P, 3) points in ``base``: of the given entities, or every valid pixel when ``None``."""
        mask = self.valid if ids is None else self.mask(ids)
        return self.points[mask]


@dataclass(frozen=True)
class DemoFrames:
    """The head Kinect's pictures of one demonstration (rendered, noise-free), for perception.

    - ``frames``: (sample index, :class:`Frame`), indices increasing from 0;
    - ``model_view``: (slot, frame, T_base_object (4, 4)): the held object alone on the table;
    - ``held``: the grasped slot (held throughout);
    - ``hand``: (T, 4, 4) the hand's forward kinematics at every sample;
    - ``true_poses``: slot → (T, 4, 4); ``centres``: slot → (T, 3) the true object centres;
    - ``object_ids``: slot → the simulator's id; ``robot_ids``: the robot's links' ids;
    - ``part_samples``: slot → (points (S, 3) object frame, part (S,) int64): points sampled on
      the mesh with their ground-truth parts (a point's part is its nearest sample's);
    - ``fused``: slot → (points (P, 3), normals (P, 3)), the object's fused model (object frame);
    - ``joints``: per frame, every robot joint's position by name (what the self filter renders
      the robot at); ``model_view_joints``: the same at the model view's picture (None: not
      recorded, and only the simulator's robot mask can filter the robot's pixels).
    """

    frames: Sequence[tuple[int, Frame]]
    model_view: tuple[str, Frame, np.ndarray]
    held: str
    hand: np.ndarray
    true_poses: Mapping[str, np.ndarray]
    centres: Mapping[str, np.ndarray]
    object_ids: Mapping[str, int]
    robot_ids: Sequence[int]
    part_samples: Mapping[str, tuple[np.ndarray, np.ndarray]]
    fused: Mapping[str, tuple[np.ndarray, np.ndarray]]
    joints: Sequence[Mapping[str, float]] | None = None
    model_view_joints: Mapping[str, float] | None = None

"""Demonstrations in memory: a task's demos, each with its robot and object trajectories.

The types every stage reads and writes (the simulator's teacher, a recorder of real
demonstrations, perception, learning): :class:`TaskData` holds one task's :class:`Demo` list;
a demo holds its :class:`ObjectTrack` per object and, when the head Kinect watched it, its
:class:`KinectFrames` and each object's :class:`PerceivedObject`. Their values are checked by
:mod:`skillprior.data.checks`; :mod:`skillprior.data.hdf5` stores them (the task file).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["DatasetError", "DatasetLockedError", "Demo", "KinectFrames", "ObjectTrack",
           "PerceivedObject", "TaskData"]


class DatasetError(ValueError):
    """A dataset file is missing, unreadable, foreign, truncated or holds invalid values."""

    def __init__(self, message: str, problems: list[str] | None = None):
        super().__init__(message)
        self.problems = list(problems) if problems else [message]


class DatasetLockedError(BlockingIOError):
    """The file is held open for writing by another process (HDF5 file locking); not checked."""


@dataclass
class ObjectTrack:
    """One object of a demonstration.

    ``role`` is free text; the demonstrator uses "grasped" (the held object, always ``o1``),
    "target" (the object acted upon), "distractor", "tool", "support".
    """

    name: str  # catalogue name, e.g. "cup"
    role: str  # "grasped" | "target" | "distractor" | "tool" ... free text
    pose: np.ndarray  # (T, 7) float64, xyz + wxyz of the object frame in base_link
    points: np.ndarray  # (P, 3) float64, point-cloud model in the object frame
    normals: np.ndarray  # (P, 3) float64 unit normals
    gt_part: np.ndarray  # (P,) int64 ground-truth part index per point (-1 = unknown)
    part_names: list[str]  # names of the ground-truth parts, indexed by gt_part
    perceived: PerceivedObject | None = None  # what the head Kinect made of it (version 3)


@dataclass
class PerceivedObject:
    """An object as perception saw it (F head-Kinect frames, T samples).

    The model is perception's own (the single-view model: the first view's segmented points
    extruded down to the table), in the object's frame; ``pose`` and ``frame_pose`` are the
    estimated poses of that frame (tracked), beside ``ObjectTrack.pose``, the true ones.
    """

    model_points: np.ndarray  # (Q, 3) float64, in the object frame
    model_normals: np.ndarray  # (Q, 3) float64 unit
    model_gt_part: np.ndarray  # (Q,) int64 index into part_names (scoring only), -1 unknown
    model_kind: np.ndarray  # (Q,) int64: 0 seen, 1 side, 2 bottom (extruded), 3 stand-in*
    # *3: the object had no segment (too flat for the table-top segmentation): the fused model
    pose: np.ndarray  # (T, 7) float64 estimated xyz + wxyz at every sample
    frame_pose: np.ndarray  # (F, 7) float64 estimated at the Kinect frames
    lost: np.ndarray  # (F,) int64 1 where the tracker had no measurement (pose carried)
    fitness: np.ndarray  # (F,) float64 share of the frame's segment explained by the model
    iou: np.ndarray  # (F,) float64 segmentation IoU of the object (Hungarian matching)
    visible: np.ndarray  # (F,) int64 pixels that truly saw the object (scoring)


@dataclass
class KinectFrames:
    """The head-Kinect frames of a demonstration (F frames; S segmented points in all).

    ``cloud_*`` is every segmented point above the table (5 mm voxels) with its frame and the
    object it was assigned to (index into the demo's objects in key order o1, o2, ...; -1: a
    segment assigned to none). ``settings``: the noise model's, segmentation's, extrusion's and
    tracker's parameters (JSON).
    """

    frame_index: np.ndarray  # (F,) int64 sample indices, strictly increasing
    camera_pose: np.ndarray  # (F, 7) float64 T_base_camera (optical frame), xyz + wxyz
    table_plane: np.ndarray  # (F, 4) float64 unit normal (up) and offset: height n.p + d
    cloud_points: np.ndarray  # (S, 3) float64 in base_link
    cloud_frame: np.ndarray  # (S,) int64 in [0, F)
    cloud_object: np.ndarray  # (S,) int64 in [-1, K)
    settings: dict = field(default_factory=dict)


@dataclass
class Demo:
    """One demonstration: time series of the robot and the objects, and its skill segments."""

    time: np.ndarray  # (T,) seconds, strictly increasing, >= 30 Hz
    joint_pos: np.ndarray  # (T, J) the robot's joints, J = len(joint_names) >= 0 (the PR2's 8:
    # torso lift + 7 arm joints in pytorch-kinematics' order)
    hand_pos: np.ndarray  # (T, 3) tool frame position in base_link
    hand_quat: np.ndarray  # (T, 4) wxyz
    objects: dict[str, ObjectTrack]  # "o1", "o2", "o3" in the task's object order
    segments: dict[str, tuple[int, int]]  # skill -> (start, end inclusive)
    object_set: int
    arm: str  # "right" | "left"
    seed: int
    joint_names: list[str]
    kinect: KinectFrames | None = None  # the head Kinect during the demo (version 3)


@dataclass
class TaskData:
    """All demonstrations of one task."""

    task: str  # "place" | "push" | "tilt" | "cut" | "pour" | "wipe"
    skills: list[str]  # in execution order, e.g. ["cut_prep", "cut"]
    demos: list[Demo]
    relevance: dict  # skill -> component -> list of {"object","part","kind","axis","coef"}
    seed: int
    attrs: dict = field(default_factory=dict)  # anything else (generator settings)

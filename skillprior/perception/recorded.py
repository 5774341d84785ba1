"""Perceive a folder of recorded depth frames and write a task file (no simulator anywhere).

    from skillprior.perception.recorded import import_frames_folder
    import_frames_folder("recordings/place_0", "outputs/data/place_recorded.h5")

The folder's layout is :mod:`skillprior.data.frames_folder`'s (depth pictures with camera
intrinsics and poses, the joints at each picture, the hand's forward kinematics, a seed point
per object not held). :func:`perceive_frames_folder` runs the truth-free head-Kinect perception
(:func:`skillprior.perception.head_kinect.perceive_demo` with ``use_truth`` off: the self filter
from the URDF at the recorded joints, the held object found by its motion with the hand, the
others by their seeds, model frames from the segments) on the depth as recorded (the noise
model off: the sensor's own noise is in it). :func:`import_frames_folder` stores the result as a
one-demo task file: each object's "true" track (``ObjectTrack.pose``, ``points``) is its
perceived one (there is no other), its parts unknown (``gt_part`` −1, no part names); the
perceived records are the file's head-Kinect records as the simulator's demos have them.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from skillprior.data import Demo, KinectFrames, ObjectTrack, PerceivedObject, TaskData, write_task
from skillprior.data.frames_folder import RecordedFrames, read_frames_folder
from skillprior.geometry import quat_wxyz
from skillprior.perception.head_kinect import PerceptionConfig, perceive_demo
from skillprior.perception.kinect import KinectNoise

__all__ = ["import_frames_folder", "perceive_frames_folder", "recorded_config"]


def recorded_config(config: PerceptionConfig | None = None) -> PerceptionConfig:
    """``config`` (default settings) for recorded depth: truth-free, the noise model off."""
    return dataclasses.replace(config or PerceptionConfig(), use_truth=False,
                               noise=KinectNoise.off())


def perceive_frames_folder(recording: RecordedFrames, *, seed: int = 0,
                           config: PerceptionConfig | None = None
                           ) -> tuple[KinectFrames, dict[str, PerceivedObject]]:
    """The truth-free perception of a read frames folder (``seed``: RANSAC's randomness)."""
    held, view = recording.model_view
    return perceive_demo(
        recording.frames, (held, view, None), times=recording.time, hand=recording.hand,
        held=held, rng=np.random.default_rng([int(seed), 1]), config=recorded_config(config),
        joints=recording.joints, model_view_joints=recording.model_view_joints,
        seeds=recording.seeds, model_view_seed=recording.model_view_seed)


def import_frames_folder(src: str | Path, out: str | Path, *, task: str | None = None,
                         seed: int = 0, config: PerceptionConfig | None = None) -> Path:
    """Perceive the frames folder ``src`` and write the one-demo task file ``out`` (atomic).

    ``task``: the task's name (default meta.json's ``task``); ``seed``: the perception's
    randomness, stored as the demo's seed; ``config``: perception settings (truth-free and
    noise-free whatever they say). The folder needs ``joint_pos`` (T, 8: torso lift and the
    arm's 7 joints) in trajectory.npz, ``skills`` and ``segments`` in meta.json, and a
    trajectory sampled at 30 Hz or more (the task file's rules). Returns ``out``.
    Bad input raises :class:`~skillprior.data.DatasetError` naming what is wrong.
    """
    from skillprior.data import DatasetError

    rec = read_frames_folder(src)
    meta = rec.meta
    name = task or meta.get("task")
    if not name:
        raise DatasetError(f"{src}: no task name (meta.json 'task' or task=...)")
    for key in ("skills", "segments", "joint_names"):
        if key not in meta:
            raise DatasetError(f"{src}/meta.json: missing {key!r} (the task file needs it)")
    if rec.joint_pos is None:
        raise DatasetError(f"{src}/trajectory.npz: missing 'joint_pos' (the task file needs "
                           "the arm's joints at every sample)")
    kinect, seen = perceive_frames_folder(rec, seed=seed, config=config)
    objects = {}
    for slot in sorted(seen, key=lambda k: int(k[1:]) if k[1:].isdigit() else k):
        o = seen[slot]
        info = rec.objects.get(slot, {})
        objects[slot] = ObjectTrack(
            name=str(info.get("name", slot)), role=str(info.get("role", "")), pose=o.pose,
            points=o.model_points, normals=o.model_normals,
            gt_part=np.full(len(o.model_points), -1, np.int64), part_names=[], perceived=o)
    demo = Demo(time=rec.time, joint_pos=rec.joint_pos, hand_pos=rec.hand[:, :3, 3].copy(),
                hand_quat=quat_wxyz(rec.hand[:, :3, :3]), objects=objects,
                segments={k: (int(v[0]), int(v[1])) for k, v in meta["segments"].items()},
                object_set=int(meta.get("object_set", 0)), arm=str(meta.get("arm", "right")),
                seed=int(seed), joint_names=list(meta["joint_names"]), kinect=kinect)
    data = TaskData(task=str(name), skills=list(meta["skills"]), demos=[demo], relevance={},
                    seed=int(seed), attrs={"source": "frames folder",
                                           "frames_folder": str(Path(src).resolve())})
    return write_task(out, data)

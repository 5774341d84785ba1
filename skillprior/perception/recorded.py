"""Perceive a folder of recorded depth frames and write a task file (no simulator anywhere).

    from skillprior.perception.recorded import import_frames_folder
    import_frames_folder("recordings/place_0", "outputs/data/place_recorded.h5")

The folder's layout is :mod:`skillprior.data.frames_folder`'s (depth pictures with camera
intrinsics and poses, the joints at each picture, the hand's forward kinematics, a seed per
object not held: a point on it or a box around it). :func:`perceive_frames_folder` runs the
truth-free head-Kinect perception (:func:`skillprior.perception.head_kinect.perceive_demo`
with ``use_truth`` off: the self filter from the URDF at the recorded joints, the held object
found by its motion with the hand, the others by their seeds, model frames from the segments)
on the depth as recorded (the noise model off: the sensor's own noise is in it).
:func:`import_frames_folder` stores the result as a one-demo task file: each object's "true"
track (``ObjectTrack.pose``, ``points``) is its perceived one (there is no other), its parts
unknown (``gt_part`` −1, no part names); the perceived records are the file's head-Kinect
records as the simulator's demos have them.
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

__all__ = ["import_frames", "import_frames_folder", "perceive_frames_folder", "recorded_config",
           "recordings"]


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


def recordings(src: str | Path) -> list[Path]:
    """The recordings under ``src``: ``src`` itself if it holds a ``meta.json`` (one
    demonstration), else its subfolders that do, sorted by name (one demonstration each).
    Raises DatasetError if there is none."""
    from skillprior.data import DatasetError

    src = Path(src)
    if (src / "meta.json").is_file():
        return [src]
    found = sorted(p for p in src.iterdir() if (p / "meta.json").is_file()) \
        if src.is_dir() else []
    if not found:
        raise DatasetError(f"{src}: no recording (a frames folder with meta.json, or "
                           "subfolders that are)")
    return found


def import_frames_folder(src: str | Path, out: str | Path, *, task: str | None = None,
                         seed: int = 0, config: PerceptionConfig | None = None,
                         progress: bool = False) -> Path:
    """Perceive the recordings under ``src`` (:func:`recordings`: one frames folder, or a folder
    of them, one demonstration each) and write them as one task file ``out`` (atomic).

    ``task``: the task's name (default the first meta.json's ``task``); ``seed``: the
    perception's randomness (demo ``i`` gets ``seed + i``); ``config``: perception settings
    (truth-free and noise-free whatever they say). Each folder needs ``joint_pos`` (T, 8: torso
    lift and the arm's 7 joints) in trajectory.npz, ``skills`` and ``segments`` in meta.json
    (the same skills in every folder), and a trajectory sampled at 30 Hz or more (the task
    file's rules). Returns ``out``. Bad input raises :class:`~skillprior.data.DatasetError`
    naming the folder and what is wrong; nothing is written then.
    """
    from tqdm.auto import tqdm

    from skillprior.data import DatasetError

    demos, name, skills = [], task, None
    folders = recordings(src)
    for i, folder in enumerate(tqdm(folders, desc="perceiving recordings", unit="demo",
                                    disable=not progress)):
        rec = read_frames_folder(folder)
        meta = rec.meta
        name = name or meta.get("task")
        if not name:
            raise DatasetError(f"{folder}: no task name (meta.json 'task' or task=...)")
        for key in ("skills", "segments", "joint_names"):
            if key not in meta:
                raise DatasetError(f"{folder}/meta.json: missing {key!r} (the task file needs it)")
        if skills is not None and list(meta["skills"]) != skills:
            raise DatasetError(f"{folder}/meta.json: skills {meta['skills']}, but "
                               f"{folders[0]} has {skills}")
        skills = list(meta["skills"])
        if rec.joint_pos is None:
            raise DatasetError(f"{folder}/trajectory.npz: missing 'joint_pos' (the task file "
                               "needs the arm's joints at every sample)")
        demos.append(_perceived_demo(rec, int(seed) + i, config))
    data = TaskData(task=str(name), skills=skills, demos=demos, relevance={},
                    seed=int(seed), attrs={"source": "frames folder",
                                           "frames_folders": [str(f.resolve()) for f in folders]})
    return write_task(out, data)


def _perceived_demo(rec: RecordedFrames, seed: int, config: PerceptionConfig | None) -> Demo:
    meta = rec.meta
    kinect, seen = perceive_frames_folder(rec, seed=seed, config=config)
    objects = {}
    for slot in sorted(seen, key=lambda k: int(k[1:]) if k[1:].isdigit() else k):
        o = seen[slot]
        info = rec.objects.get(slot, {})
        objects[slot] = ObjectTrack(
            name=str(info.get("name", slot)), role=str(info.get("role", "")), pose=o.pose,
            points=o.model_points, normals=o.model_normals,
            gt_part=np.full(len(o.model_points), -1, np.int64), part_names=[], perceived=o)
    return Demo(time=rec.time, joint_pos=rec.joint_pos, hand_pos=rec.hand[:, :3, 3].copy(),
                hand_quat=quat_wxyz(rec.hand[:, :3, :3]), objects=objects,
                segments={k: (int(v[0]), int(v[1])) for k, v in meta["segments"].items()},
                object_set=int(meta.get("object_set", 0)), arm=str(meta.get("arm", "right")),
                seed=int(seed), joint_names=list(meta["joint_names"]), kinect=kinect)


def import_frames(src, out, options, progress: bool) -> dict:
    """:func:`import_frames_folder` as an importer (``skillprior.data.importers``' signature):
    ``options`` may hold ``task`` and ``seed``; returns the summary of what was read and
    written."""
    unknown = sorted(set(options) - {"task", "seed"})
    if unknown:
        raise ValueError(f"format=frames takes the options task and seed; got {unknown}")
    n = len(recordings(src))
    path = import_frames_folder(src, out, task=options.get("task"),
                                seed=int(options.get("seed", 0)), progress=progress)
    from skillprior.data import read_task

    data = read_task(path)
    return {"source": str(src), "out": str(path), "task": data.task, "demos": n,
            "samples": int(sum(len(d.time) for d in data.demos)), "skills": data.skills}

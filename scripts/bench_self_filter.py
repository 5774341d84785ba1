"""Benchmark the self filter from the URDF: seconds per frame, and its recall and precision.

    .venv/bin/python scripts/bench_self_filter.py [--poses 8] [--out outputs/bench/self_filter.json]

A table scene with a box is rendered (SAPIEN) with the right arm at ``--poses`` random
configurations about the ready pose (with at least 2000 robot pixels); for each picture the
self filter
(:class:`skillprior.perception.self_filter.SelfFilter`: forward kinematics of the URDF, numpy
z-buffer, depth comparison) is timed (the body model's load once, then the rendering of the
robot's depth and the mask) and scored against the simulator's robot mask (recall, precision on
the noise-free and the Kinect-noised depth). The JSON holds the median and maximum seconds, the
scores' minimum and median, and the load average before and after. The last line printed is the
JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import trimesh

from skillprior.perception.kinect import KinectNoise, apply_noise
from skillprior.perception.self_filter import SelfFilter
from skillprior.runs.folders import write_json_atomic
from skillprior.runs.machine import load_average, machine_stamp
from skillprior.sim.world.scene import READY_RIGHT_ARM, SceneObject, TableScene, place_on_table


def measure(poses: int, seed: int = 0) -> dict:
    """Seconds and scores of the self filter on ``poses`` pictures."""
    box = trimesh.creation.box((0.12, 0.08, 0.10))
    scene = TableScene([SceneObject("box", box, place_on_table(box, x=0.62, y=-0.12))])
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    sf = SelfFilter()
    load_s = time.perf_counter() - start
    seconds, scores = [], {"clean": [], "noisy": []}
    while len(scores["clean"]) < poses:
        scene.set_joint_positions({k: v + rng.normal(0, 0.2) for k, v in READY_RIGHT_ARM.items()})
        frame = scene.render(color=False)
        if frame.mask(scene.robot_ids).sum() < 2000:  # the arm out of view: draw another
            continue
        joints = scene.joint_positions()
        for name, seen in (("clean", frame),
                           ("noisy", apply_noise(frame, KinectNoise(), rng))):
            start = time.perf_counter()
            mask = sf.mask(seen.depth, seen.valid, joints, frame.T_base_camera, frame.intrinsics)
            seconds.append(time.perf_counter() - start)
            truth = seen.mask(scene.robot_ids)
            both = float((mask & truth).sum())
            scores[name].append({"recall": both / max(truth.sum(), 1),
                                 "precision": both / max(mask.sum(), 1),
                                 "robot_pixels": int(truth.sum())})
    summary = {name: {key: {"min": min(s[key] for s in rows),
                            "median": statistics.median(s[key] for s in rows)}
                      for key in ("recall", "precision", "robot_pixels")}
               for name, rows in scores.items()}
    return {"poses": poses, "body_load_s": load_s,
            "frame_s": {"median": statistics.median(seconds), "max": max(seconds)},
            "scores": summary}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--poses", type=int, default=8)
    parser.add_argument("--out", default="outputs/bench/self_filter.json")
    args = parser.parse_args()
    if args.poses < 1:
        parser.error("--poses must be at least 1")
    stamp = machine_stamp()
    result = {**measure(args.poses), **stamp, "load_average_end": load_average()}
    write_json_atomic(args.out, result)
    print(json.dumps(result))


if __name__ == "__main__":
    main()

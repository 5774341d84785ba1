"""Benchmark the head Kinect's perception during demonstrations: added seconds and its figures.

    .venv/bin/python scripts/bench_perception.py [--tasks place,push] [--demos 1]
                                                 [--out outputs/bench/perception.json]

For each task, ``--demos`` demonstrations of object set 0 (the generator's seeds, run seed 0) are
recorded twice by the same teacher, with the perception (the default, truth-free) on and off (the
demo itself is the same: its random stream does not depend on it). The JSON holds per task the
median wall seconds per demo with and without, the perception's own seconds
(``DemoInfo.perception_s``: render, noise, segmentation, models, tracking), the number of frames,
the objects' first-frame segmentation IoU, and the median and 95th-percentile tracking error (mm,
degrees) of the objects that are not held, over the frames where they were not lost, with the lost
share; and the load average before and after (a figure from a shared machine says so). The teacher's
scene is built and its renderer warmed up before timing. The last line printed is the JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from skillprior.apps.generate import perceive
from skillprior.geometry import xyzwxyz_to_poses
from skillprior.perception.tracking import error_summary, pose_errors
from skillprior.runs.folders import write_json_atomic
from skillprior.runs.machine import load_average, machine_stamp
from skillprior.sim.tasks import TASK_NAMES, get_task
from skillprior.sim.teach.demonstrator import Demonstrator, DemonstratorConfig
from skillprior.sim.teach.generate import demo_seed


def bench_task(name: str, n_demos: int) -> dict:
    task = get_task(name)
    on = Demonstrator(task, 0)
    off = Demonstrator(task, 0, DemonstratorConfig(perceive=False))
    on.scene.render()  # build the scene and compile the shaders before timing
    off._scene = on.scene  # the same scene: only the perception differs
    with_s, without_s, perception_s, frames, iou, mm, deg, lost = [], [], [], [], [], [], [], []
    for i in range(n_demos):
        seed = demo_seed(0, name, 0, i)
        start = time.perf_counter()
        demo, info, _ = on.demonstrate(seed, perceive)
        with_s.append(time.perf_counter() - start)
        start = time.perf_counter()
        off.demonstrate(seed)
        without_s.append(time.perf_counter() - start)
        perception_s.append(info.perception_s)
        k = demo.kinect.frame_index
        frames.append(len(k))
        for slot, o in demo.objects.items():
            seen = o.perceived
            iou.append(float(seen.iou[0]))
            if slot == "o1":
                continue
            e_mm, e_deg = pose_errors(xyzwxyz_to_poses(seen.frame_pose),
                                      xyzwxyz_to_poses(o.pose[k]))
            ok = seen.lost == 0
            mm += e_mm[ok].tolist()
            deg += e_deg[ok].tolist()
            lost += seen.lost.tolist()
    return {"demos": n_demos, "frames_per_demo": statistics.median(frames),
            "demo_s_with": statistics.median(with_s), "demo_s_without":
            statistics.median(without_s), "perception_s": statistics.median(perception_s),
            "added_s": statistics.median(np.subtract(with_s, without_s).tolist()),
            "first_frame_iou": {"min": min(iou), "median": statistics.median(iou)},
            **error_summary(np.array(mm), np.array(deg)),
            "lost_fraction": float(np.mean(lost)) if lost else 0.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tasks", default=",".join(TASK_NAMES))
    parser.add_argument("--demos", type=int, default=1)
    parser.add_argument("--out", default="outputs/bench/perception.json")
    args = parser.parse_args()
    stamp = machine_stamp()
    result = {"tasks": {t: bench_task(t, args.demos) for t in args.tasks.split(",")},
              **stamp, "load_average_end": load_average()}
    write_json_atomic(args.out, result)
    print(json.dumps(result))


if __name__ == "__main__":
    main()

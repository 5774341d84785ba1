"""Benchmark the head Kinect's render: seconds of the first frame and of the later ones.

    .venv/bin/python scripts/bench_render.py [--frames 10] [--out outputs/bench/render.json]

A table scene with a box and a can (tests/test_scene.py's) is built and rendered ``--frames``
times (640×480, on the CPU through lavapipe where there is no GPU). The first frame compiles the
shaders; the JSON holds its seconds, the median and maximum of the later frames' seconds, and the
load average (1, 5, 15 min) before and after, so that a figure from a shared machine says so.
The last line printed is the JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import trimesh

from skillprior.runs.folders import write_json_atomic
from skillprior.runs.machine import load_average, machine_stamp
from skillprior.sim.world.scene import SceneObject, TableScene, place_on_table


def render_seconds(frames: int) -> list[float]:
    """Wall seconds of each of ``frames`` renders of a new box-and-can scene."""
    box = trimesh.creation.box((0.20, 0.12, 0.08))
    can = trimesh.creation.cylinder(radius=0.04, height=0.15, sections=48)
    scene = TableScene([SceneObject("box", box, place_on_table(box, 0.70, 0.0)),
                        SceneObject("can", can, place_on_table(can, 0.65, 0.28))])
    seconds = []
    for _ in range(frames):
        start = time.perf_counter()
        scene.render()
        seconds.append(time.perf_counter() - start)
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--out", default="outputs/bench/render.json")
    args = parser.parse_args()
    if args.frames < 2:
        parser.error("--frames must be at least 2 (the first frame and a later one)")
    stamp = machine_stamp()
    seconds = render_seconds(args.frames)
    later = seconds[1:]
    result = {"frames": args.frames, "first_frame_s": seconds[0],
              "later_frame_s": {"median": statistics.median(later), "max": max(later)},
              **stamp, "load_average_end": load_average()}
    write_json_atomic(args.out, result)
    print(json.dumps(result))


if __name__ == "__main__":
    main()

"""Writes a robomimic-style HDF5 file of a pushing task with h5py and numpy alone.

Nothing here imports skillprior: the file stands for a lab's own recording. One skill: the
gripper, holding a short stick (the pusher), pushes a box across the table onto a flat target
pad; five demos with different box and pad positions, recorded at 20 Hz, quaternions in xyzw
(robosuite's order), the box's point cloud in the robot base frame at the first sample.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

FPS = 20.0
TABLE_Z = 0.70
HALF_BOX = np.array([0.04, 0.04, 0.04])
STICK = np.array([0.015, 0.015, 0.06])  # half extents of the pusher below the hand
GRIP = np.array([0.0, 0.0, -0.10])      # the pusher's centre below the hand


def box_cloud(half: np.ndarray, n_per_face: int, rng: np.random.Generator) -> np.ndarray:
    """(6 n, 3) points on the surface of a box centred at the origin."""
    pts = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = rng.uniform(-half, half, size=(n_per_face, 3))
            p[:, axis] = sign * half[axis]
            pts.append(p)
    return np.concatenate(pts)


def pad_obj(path: Path, half: float = 0.06, thick: float = 0.005) -> Path:
    """A flat box (the target pad) as a Wavefront OBJ, faces counter-clockwise from outside."""
    v = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (0.0, thick)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    lines = [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v]
    lines += ["f " + " ".join(str(i + 1) for i in q) for q in quads]
    path.write_text("\n".join(lines) + "\n")
    return path


def yaw_xyzw(a: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(a / 2), np.cos(a / 2)])


def push_demo(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """One demo's obs arrays: approach behind the box, push it onto the pad, rest."""
    box0 = np.array([rng.uniform(0.50, 0.60), rng.uniform(-0.15, 0.15), TABLE_Z + HALF_BOX[2]])
    push = rng.uniform(0.12, 0.22)
    pad = np.array([box0[0] + push, box0[1] + rng.normal(0, 0.005), TABLE_Z])
    start = np.array([0.35, box0[1] + rng.normal(0, 0.03), 0.95])
    contact = np.array([box0[0] - HALF_BOX[0] - STICK[0], box0[1], box0[2]]) - GRIP
    end = contact + np.array([push, 0.0, 0.0])
    n1, n2 = int(rng.integers(30, 40)), int(rng.integers(30, 40))
    s1 = np.linspace(0, 1, n1)[:, None]
    s2 = np.linspace(0, 1, n2)[1:, None]
    b1, b2 = 3 * s1**2 - 2 * s1**3, 3 * s2**2 - 2 * s2**3
    hand = np.concatenate([start + b1 * (contact - start), contact + b2 * (end - contact)])
    hand[:n1, 2] += 0.05 * np.sin(np.pi * s1[:, 0])  # over the table, then down behind the box
    T = len(hand)
    box = np.tile(box0, (T, 1))
    box[n1:, 0] += b2[:, 0] * push
    yaw = rng.uniform(-0.3, 0.3)
    return {"robot0_eef_pos": hand, "robot0_eef_quat": np.tile([1.0, 0.0, 0.0, 0.0], (T, 1)),
            "pusher_pos": hand + GRIP, "pusher_quat": np.tile([1.0, 0.0, 0.0, 0.0], (T, 1)),
            "box_pose": np.concatenate([box, np.tile(yaw_xyzw(0.0), (T, 1))], axis=1),
            "pad_pos": np.tile(pad, (T, 1)), "pad_quat": np.tile(yaw_xyzw(yaw), (T, 1)),
            "robot0_joint_pos": rng.normal(0.0, 0.1, (T, 7)), "n_approach": np.array(n1)}


def write_push_file(path: Path, n_demos: int = 5, seed: int = 0) -> Path:
    """A robomimic-style file: data/demo_<n>/obs/..., actions, rewards, dones; env_args."""
    rng = np.random.default_rng(seed)
    stick = box_cloud(STICK, 40, rng)
    box_model = box_cloud(HALF_BOX, 80, rng)
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_args"] = json.dumps({"env_name": "PushBox", "env_type": 1,
                                             "env_kwargs": {}})
        total = 0
        for i in range(n_demos):
            obs = push_demo(rng)
            T = len(obs["robot0_eef_pos"])
            g = data.create_group(f"demo_{i}")
            g.attrs["num_samples"] = T
            o = g.create_group("obs")
            for k, v in obs.items():
                if k != "n_approach":
                    o[k] = v
            o["pusher_cloud"] = stick  # (P, 3) in the pusher's frame
            # the box's cloud as a camera would give it: in the base frame, first sample
            o["box_cloud"] = box_model + obs["box_pose"][0, :3]
            o["box_cloud_labels"] = (box_model[:, 0] < -HALF_BOX[0] + 1e-9).astype(np.int64) - 1
            g["actions"] = np.diff(obs["robot0_eef_pos"], axis=0, append=obs["robot0_eef_pos"][-1:])
            g["rewards"] = np.zeros(T)
            g["dones"] = np.zeros(T, dtype=np.int64)
            total += T
        data.attrs["total"] = total
    return path


MAPPING = """\
task: push_box
skills: [push_to_target]
quat_order: xyzw
time: {fps: 20}
hand: {position: robot0_eef_pos, orientation: robot0_eef_quat}
joints: {key: robot0_joint_pos}
objects:
  - {name: pusher, role: grasped, position: pusher_pos, orientation: pusher_quat,
     points: pusher_cloud}
  - {name: box, role: target, pose: box_pose, points: box_cloud, points_frame: base,
     labels: box_cloud_labels, part_names: [back_face]}
  - {name: pad, role: target, position: pad_pos, orientation: pad_quat, model_file: pad.obj}
segments: {whole: push_to_target}
relevance:
  push_to_target:
    x: [{object: o3, part: whole, kind: pos, axis: x, coef: 1.0}]
    y: [{object: o3, part: whole, kind: pos, axis: y, coef: 1.0}]
"""


def write_push_example(directory: Path, n_demos: int = 5, seed: int = 0) -> tuple[Path, Path]:
    """(demos.hdf5, mapping.yaml) in ``directory``, with the pad's mesh beside the mapping."""
    directory = Path(directory)
    pad_obj(directory / "pad.obj")
    (directory / "mapping.yaml").write_text(MAPPING)
    return write_push_file(directory / "demos.hdf5", n_demos, seed), directory / "mapping.yaml"

"""Generate the demonstration datasets of the six tasks (or a plug-in task's, docs/tasks.md),
perceived by the head Kinect.

    python -m skillprior.apps.generate task=place seed=0 out=outputs/data/place.h5
    python -m skillprior.apps.generate task=all seed=0             # outputs/data/<task>.h5
    python -m skillprior.apps.generate task=cut sim.n_per_set=1 png=true
    python -m skillprior.apps.generate task=all sim=quick           # 2 demos per object set
    python -m skillprior.apps.generate task=all jobs=2              # two tasks at a time
    python -m skillprior.apps.generate task=place perception_truth=true  # with simulator truth
    python -m skillprior.apps.generate task=my_lab.tasks:StackTask  # a plug-in task

A Hydra app (``conf/generate.yaml``; run directory under ``outputs/generate/``). ``task`` is the
project's ``conf/task/`` group (``task=all`` composes the six); without ``out`` each task goes
to its ``task.<name>.file`` (``${data_dir}/<name>.h5``), where the training and experiment apps
read it. The demonstrations are :mod:`skillprior.sim.teach.generate`'s; :func:`perceive` is
what the robot makes of each demo's head-Kinect frames
(:func:`skillprior.perception.head_kinect.perceive_demo`).
"""

from __future__ import annotations

import functools
from pathlib import Path

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from scipy.spatial import cKDTree

from skillprior.data import Demo
from skillprior.data.frames import DemoFrames
from skillprior.perception.head_kinect import PerceptionConfig, PerceptionError, perceive_demo
from skillprior.runs.task_configs import command
from skillprior.sim.tasks.registry import resolve_config_tasks
from skillprior.sim.teach.demonstrator import DemoError
from skillprior.sim.teach.generate import (
    check_flag,
    check_seed,
    check_writable,
    sim_settings,
    task_paths,
    write_parallel,
    write_tasks,
)


def perceive(demo: Demo, frames: DemoFrames, use_truth: bool = False) -> None:
    """The head Kinect's perception of ``demo`` from its ``frames``, stored in it
    (``demo.kinect``, every object's ``perceived``); its noise from ``[demo.seed, 1]``.
    By default without the simulator's truth, as a real robot perceives (the URDF self filter
    at the recorded joints, the objects named by seed points: each one's true centre at the
    first frame, given as the points a user would click; the held object found by its motion
    with the hand and its grasp registered; see :mod:`skillprior.perception.head_kinect`).
    ``use_truth`` True: the simulator's robot mask, ids and true poses name, frame and grasp
    the objects instead (the truth-assisted mode).

    An object not held that has no segment in the first frame (a spatula flatter than the
    segmentation's 1 cm) keeps its fused model as a stand-in (``model_kind`` 3) and is never
    tracked; a held object without one raises :class:`DemoError` ("perception": the
    demonstrator draws another layout)."""
    trees = {slot: (cKDTree(points), part) for slot, (points, part) in frames.part_samples.items()}

    def label_points(slot: str, points: np.ndarray) -> np.ndarray:
        tree, part = trees[slot]
        return part[tree.query(points)[1]].astype(np.int64)

    slot, _, T_pic = frames.model_view
    T0 = frames.true_poses[slot][0]  # the seed in the held object's picture: its centre there
    pic_seed = T_pic[:3, :3] @ (T0[:3, :3].T @ (frames.centres[slot][0] - T0[:3, 3])) \
        + T_pic[:3, 3]
    try:
        kinect, perceived = perceive_demo(
            frames.frames, frames.model_view, times=demo.time, hand=frames.hand,
            true_poses=frames.true_poses, centres=frames.centres, held=frames.held,
            object_ids=frames.object_ids, robot_ids=frames.robot_ids, label_points=label_points,
            rng=np.random.default_rng([int(demo.seed), 1]),
            config=PerceptionConfig(use_truth=use_truth), fallback=frames.fused,
            joints=frames.joints, model_view_joints=frames.model_view_joints,
            seeds={s: c[0] for s, c in frames.centres.items() if s != frames.held},
            model_view_seed=pic_seed)
    except PerceptionError as err:
        raise DemoError("perception", str(err)) from err
    demo.kinect = kinect
    for slot, seen in perceived.items():
        demo.objects[slot].perceived = seen


@hydra.main(config_path="pkg://skillprior.conf", config_name="generate", version_base="1.3")
def _app(cfg: DictConfig) -> None:
    """The Hydra entry point (``conf/generate.yaml``; ``task`` is the ``conf/task/`` group)."""
    names = list(resolve_config_tasks(cfg.task))  # plug-ins (task.<name>.spec) resolved
    png_dir = None
    if cfg.png:
        png_dir = Path(HydraConfig.get().runtime.output_dir) / "png"
    if cfg.out is None:  # where the other apps read each task (conf/task/<name>.yaml)
        targets = [(n, Path(cfg.task[n].file) if n in cfg.task and "file" in cfg.task[n]
                    else Path(cfg.data_dir) / f"{n}.h5") for n in names]
    else:
        targets = task_paths(names, cfg.out)
    truth = check_flag(cfg.get("perception_truth", False), "perception_truth")
    kwargs = {**sim_settings(cfg.sim), "png_dir": png_dir, "progress": bool(cfg.progress),
              "perception": functools.partial(perceive, use_truth=truth)}
    seed = check_seed(cfg.seed)
    for _, path in targets:  # every file's directory, before the first demo is generated
        check_writable(path)
    jobs = int(cfg.get("jobs", 1))
    if jobs > 1 and len(targets) > 1:
        for path in write_parallel(targets, seed, min(jobs, len(targets)), kwargs):
            print(path)
        return
    for name, path in targets:
        print(write_tasks(name, seed=seed, out=path, **kwargs)[0])


main = command(_app)


if __name__ == "__main__":
    main()

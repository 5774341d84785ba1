"""Which inputs perception works from: what the head Kinect saw, or the simulator's truth.

    data = with_inputs(read_task(path), "single_view_tracked")   # the default everywhere
    data = with_inputs(read_task(path), "fused_true")            # the oracle, for comparison

The task file (format 3 on) holds both: each object's 4-view fused model and true poses, and what
perception made of the demo (the single-view model and the tracked poses,
:class:`~skillprior.data.PerceivedObject`). :func:`with_inputs` returns the task with
each object's ``points`` / ``normals`` / ``gt_part`` / ``pose`` the chosen ones
(:func:`select_inputs`), so parts, matching and features run unchanged on either.
"""

from __future__ import annotations

import dataclasses
import logging

from skillprior.data.demonstration import TaskData

log = logging.getLogger(__name__)

DEFAULT_INPUTS = "single_view_tracked"
ORACLE_INPUTS = "fused_true"

MODELS = ("single_view", "fused")
POSES = ("tracked", "true")

INPUTS = {"single_view_tracked": ("single_view", "tracked"), "fused_true": ("fused", "true"),
          "single_view_true": ("single_view", "true"), "fused_tracked": ("fused", "tracked")}
"""``inputs`` → (model, poses) of :func:`select_inputs`: what
the robot saw (the single-view models and tracked poses, the default) or the oracle (the fused
4-view models and the true poses), and the two mixtures."""


def has_perception(data: TaskData) -> bool:
    """Whether the file holds head-Kinect records (every demo has them or none)."""
    return bool(data.demos) and all(o.perceived is not None for d in data.demos
                                    for o in d.objects.values())


def with_inputs(data: TaskData, inputs: str = DEFAULT_INPUTS) -> TaskData:
    """``data`` with every object's model and poses the ``inputs``' ones (:data:`INPUTS`)."""
    if inputs not in INPUTS:
        raise ValueError(f"inputs must be one of {sorted(INPUTS)}, got {inputs!r}")
    model, poses = INPUTS[inputs]
    return select_inputs(data, model=model, poses=poses)


def resolve_inputs(data: TaskData, inputs: str = DEFAULT_INPUTS) -> str:
    """``inputs``, or :data:`ORACLE_INPUTS` with a warning when ``data`` holds no head-Kinect
    records (files written without them, e.g. :mod:`skillprior.sim.fake`'s)."""
    if inputs not in INPUTS:
        raise ValueError(f"inputs must be one of {sorted(INPUTS)}, got {inputs!r}")
    if inputs != ORACLE_INPUTS and not has_perception(data):
        log.warning("%s: the file holds no head-Kinect records; using the fused models and "
                    "true poses (inputs=%s) instead of inputs=%s", data.task, ORACLE_INPUTS,
                    inputs)
        return ORACLE_INPUTS
    return inputs


def select_inputs(data: TaskData, model: str = "single_view", poses: str = "tracked"
                  ) -> TaskData:
    """``data`` with each object's model and poses taken from perception or the truth.

    ``model``: "single_view" (``perceived.model_*``) or "fused" (the file's ``points``);
    ``poses``: "tracked" (``perceived.pose``) or "true" (the file's ``pose``). ValueError if
    the file holds no perception records and they are asked for.
    """
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    if poses not in POSES:
        raise ValueError(f"poses must be one of {POSES}, got {poses!r}")
    if model == "fused" and poses == "true":
        return data
    demos = []
    for i, demo in enumerate(data.demos):
        objects = {}
        for slot, track in demo.objects.items():
            seen = track.perceived
            if seen is None:
                raise ValueError(f"demo {i}, {slot}: the file holds no perception records "
                                 f"(model={model!r}, poses={poses!r} need them); generate "
                                 "it with the head Kinect on, or use model=fused poses=true")
            kw = {}
            if model == "single_view":
                kw |= {"points": seen.model_points, "normals": seen.model_normals,
                       "gt_part": seen.model_gt_part}
            if poses == "tracked":
                kw["pose"] = seen.pose
            objects[slot] = dataclasses.replace(track, **kw)
        demos.append(dataclasses.replace(demo, objects=objects))
    return dataclasses.replace(data, demos=demos)

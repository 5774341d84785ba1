"""Which inputs perception works from: what the head Kinect saw, or the simulator's truth.

    data = with_inputs(read_task(path), "single_view_tracked")   # the default everywhere
    data = with_inputs(read_task(path), "fused_true")            # the oracle, for comparison

The task file (format 3) holds both: each object's 4-view fused model and true poses, and what
perception made of the demo (the single-view model and the tracked poses,
:class:`~skillprior.data.task_file.PerceivedObject`). :func:`with_inputs` returns the task with
each object's ``points`` / ``normals`` / ``gt_part`` / ``pose`` the chosen ones
(:func:`skillprior.perception.head_kinect.select_inputs`), so parts, matching and features run
unchanged on either.
"""

from __future__ import annotations

import logging

from skillprior.data.demonstration import TaskData
from skillprior.perception.head_kinect import select_inputs

log = logging.getLogger(__name__)

DEFAULT_INPUTS = "single_view_tracked"
ORACLE_INPUTS = "fused_true"

INPUTS = {"single_view_tracked": ("single_view", "tracked"), "fused_true": ("fused", "true"),
          "single_view_true": ("single_view", "true"), "fused_tracked": ("fused", "tracked")}
"""``inputs`` → (model, poses) of :func:`skillprior.perception.head_kinect.select_inputs`: what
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

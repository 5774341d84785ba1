"""The controls of the execution harness: skills made from a task's rules, not learned.

* :func:`feature_names_of` — a task's feature names in the training order;
* :func:`rule_skill` — a skill whose goal offset is the task's noise-free rule (the harness's
  reference, the ground-truth control; displaced by
  :func:`skillprior.skill.plan.displace_goal` it is the sabotaged control).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from skillprior.names import AXES, COMPONENTS, KINDS, feature_name
from skillprior.sim.tasks.task import Task
from skillprior.skill import Skill


def feature_names_of(task: Task) -> list[str]:
    """The task's feature names in the training order (object-major, part, pos xyz, len xyz)."""
    names = []
    for k, slot in enumerate(task.slots):
        for i, _ in enumerate(task.part_names[slot]):
            names += [feature_name(kind, k + 1, i + 1, a) for kind in KINDS for a in AXES]
    return names


def rule_skill(task: Task, skill: str, feature_names: Sequence[str] | None = None,
               shape_bias: np.ndarray | None = None, n_basis: int = 4) -> Skill:
    """A :class:`Skill` whose goal offset is the task's noise-free rule exactly.

    ``w_j0`` = the rule's coefficient of feature j, ``b_0`` = its constant; the Gaussians' weights
    are ``shape_bias`` (3, K) (default zero: a straight, minimum-jerk-like path). Used as the
    harness's reference (it must succeed) and to test the execution without learning.
    """
    names = list(feature_names or feature_names_of(task))
    index = {n: j for j, n in enumerate(names)}
    weights = np.zeros((len(names), 3, n_basis + 1))
    bias = np.zeros((3, n_basis + 1))
    if shape_bias is not None:
        bias[:, 1:] = shape_bias
    parts = task.part_names
    for d, goal in enumerate(task.rules[skill].goals()):
        bias[d, 0] = goal.expr.const
        for (slot, part, kind, axis), coef in goal.expr.coefs.items():
            k = task.slots.index(slot)
            name = feature_name(kind, k + 1, parts[slot].index(part) + 1, axis)
            weights[index[name], d, 0] = coef
    selected = np.abs(weights).sum(axis=2).T > 0
    return Skill(names, list(COMPONENTS), torch.as_tensor(weights), torch.as_tensor(bias),
                 torch.as_tensor(selected),
                 metadata={"task": task.name, "skill": skill, "prior": "rule"})

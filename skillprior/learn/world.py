"""The structure of a world of skills: features per component, parts per scene, relevant fraction.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from skillprior.data.skill_data import SkillData
from skillprior.learn.priors import relevant_fraction
from skillprior.names import FEATURES_PER_PART


def world_structure(skills: Mapping[str, SkillData], names: Sequence[str]) -> dict:
    """The structure of the world the skills ``names`` come from.

    * ``features_per_component``: M, the rows of Φ, averaged over the skills (every component
      of a skill has the same M features; paper: 25–31, "375 to 465 parameters" = 3 · 5 · M);
    * ``parts_per_scene``: M / :data:`FEATURES_PER_PART` (6: position and size along x, y, z),
      averaged over the skills of each task and then over the tasks (paper: ~4.5);
    * ``relevant_fraction``: relevant (feature, component) pairs over all pairs of the skills
      (paper: 9.97 %).

    Also ``per_task`` {task: {parts_per_scene, features_per_component, relevant_fraction}} and
    ``n_skills``.
    """
    if not names:
        raise ValueError("world_structure: no skills")
    by_task: dict[str, list[str]] = {}
    for n in names:
        by_task.setdefault(skills[n].task, []).append(n)
    per_task = {}
    for task, ns in by_task.items():
        m = float(np.mean([skills[n].n_features for n in ns]))
        per_task[task] = {"parts_per_scene": m / FEATURES_PER_PART,
                          "features_per_component": m,
                          "relevant_fraction": relevant_fraction([skills[n].labels for n in ns])}
    return {
        "parts_per_scene": float(np.mean([t["parts_per_scene"] for t in per_task.values()])),
        "features_per_component": float(np.mean([skills[n].n_features for n in names])),
        "relevant_fraction": relevant_fraction([skills[n].labels for n in names]),
        "n_skills": len(names),
        "per_task": per_task,
    }

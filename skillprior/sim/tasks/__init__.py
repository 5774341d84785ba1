"""The paper's six tasks, one module each: place, push, tilt, cut, pour, wipe (nine skills);
a user's task is a :class:`Task` subclass in any module, found by
:func:`resolve_task` (``"my_lab.tasks:StackTask"`` or a ``skillprior.tasks`` entry point).

Each module declares its object sets, skills, relevance rules (documented in its docstring),
the demonstrator's way points, how objects move and a success check; see
:mod:`skillprior.sim.tasks.task` for the contract and :mod:`skillprior.sim.tasks.features`
for the feature conventions.

>>> task = get_task("pour")                          # or "my_lab.tasks:StackTask" (registry)
>>> task.skills, task.relevance()["pour"]["y"]      # the ground-truth relevant features
>>> relevance_fraction()                            # over all nine skills

``feature_counts`` / ``relevance_fraction`` count the relevant share of the features a skill
sees, and :func:`declared_structure` gives the figures to compare with the paper's (about 4.5 parts
per scene, 25–31 features per skill component, 9.97 % of them relevant). ``granularity``:

- ``"task"`` (default; ``"paper"`` is the same): the task parts, the paper's granularity (its
  parts came from interactions, Sec. III-A): each object is one part as a whole, plus its
  affordance-bearing parts (:attr:`Task.affordance_parts`), so a distractor is one part;
  M = 6 · Σ_slots (1 + n_affordance);
- ``"catalogue"``: for comparison, the whole object plus every catalogue part of object set 0
  (6 features each).
"""

from __future__ import annotations

from skillprior.data.affordance import LabelledCloud
from skillprior.names import AXES, WHOLE
from skillprior.sim.tasks.cut import CutTask
from skillprior.sim.tasks.features import PartFeatures
from skillprior.sim.tasks.object_sets import ObjectChoice, ObjectSet
from skillprior.sim.tasks.outcomes import Success
from skillprior.sim.tasks.place import PlaceTask
from skillprior.sim.tasks.pour import PourTask
from skillprior.sim.tasks.push import PushTask
from skillprior.sim.tasks.registry import (
    BUILTIN_TASKS,
    ENTRY_POINT_GROUP,
    TaskSpecError,
    UnknownTaskError,
    get_task,
    resolve_task,
    task_name,
    task_names,
)
from skillprior.sim.tasks.rollouts import Layout, Rollout, SkillContext, Waypoint
from skillprior.sim.tasks.rules import Goal, Linear, SkillRule, pos, size
from skillprior.sim.tasks.task import Task
from skillprior.sim.tasks.tilt import TiltTask
from skillprior.sim.tasks.wipe import WipeTask

__all__ = [
    "BUILTIN_TASKS",
    "ENTRY_POINT_GROUP",
    "TASKS",
    "TASK_NAMES",
    "WHOLE",
    "CutTask",
    "Goal",
    "LabelledCloud",
    "Layout",
    "Linear",
    "ObjectChoice",
    "ObjectSet",
    "PartFeatures",
    "PlaceTask",
    "PourTask",
    "PushTask",
    "Rollout",
    "SkillContext",
    "SkillRule",
    "Success",
    "Task",
    "TaskSpecError",
    "TiltTask",
    "UnknownTaskError",
    "Waypoint",
    "WipeTask",
    "declared_structure",
    "feature_counts",
    "get_task",
    "pos",
    "relevance_fraction",
    "resolve_task",
    "size",
    "task_name",
    "task_names",
]

TASKS: dict[str, type[Task]] = BUILTIN_TASKS
"""The paper's six tasks by name (plug-in tasks: :func:`resolve_task`)."""
TASK_NAMES: tuple[str, ...] = tuple(TASKS)
"""The six built-in tasks' names, in the paper's order (the default task list)."""


GRANULARITIES = ("task", "paper", "catalogue")


def _parts_per_slot(task: Task, granularity: str) -> dict[str, int]:
    if granularity not in GRANULARITIES:
        raise ValueError(f"granularity must be one of {GRANULARITIES}, got {granularity!r}")
    if granularity == "catalogue":
        return {slot: 1 + len(p) for slot, p in task.catalogue_part_names(0).items()}
    return {slot: len(p) for slot, p in task.task_part_names.items()}


def feature_counts(task: Task | str, granularity: str = "task"
                   ) -> dict[str, tuple[int, int]]:
    """skill → (relevant (feature, component) pairs, all pairs = 3 components × M features)."""
    task = get_task(task) if isinstance(task, str) else task
    m = 6 * sum(_parts_per_slot(task, granularity).values())
    out = {}
    for skill in task.skills:
        rel = sum(len(terms) for terms in task.rules[skill].relevance().values())
        out[skill] = (rel, len(AXES) * m)
    return out


def relevance_fraction(tasks=TASK_NAMES, granularity: str = "task") -> float:
    """The share of relevant (feature, component) pairs over all skills of ``tasks``
    (the paper reports 9.97 % over its nine skills)."""
    rel = tot = 0
    for name in tasks:
        for r, n in feature_counts(name, granularity).values():
            rel, tot = rel + r, tot + n
    return rel / tot


def declared_structure(tasks=TASK_NAMES) -> dict:
    """The simulated world's structure beside the paper's (JSON-able).

    ``parts_per_scene``: mean over ``tasks`` of the task parts in a scene (whole objects plus
    affordance parts; the paper: about 4.5); ``features_per_component``: ``{"per_skill":
    {skill: M}, "mean": mean over skills}`` (the paper: 25–31); ``relevant_fraction``: the share
    of relevant (feature, component) pairs over all skills (the paper: 9.97 %), and
    ``per_task`` the parts per scene and relevant fraction of each task.
    """
    tasks = list(tasks)
    if not tasks:
        raise ValueError("tasks: expected at least one task name")
    per_skill, parts, per_task = {}, [], {}
    for name in tasks:
        task = get_task(name)
        n = sum(len(p) for p in task.task_part_names.values())
        parts.append(n)
        for skill in task.skills:
            per_skill[skill] = 6 * n
        per_task[name] = {"parts_per_scene": n,
                          "relevant_fraction": relevance_fraction([name])}
    return {
        "parts_per_scene": float(sum(parts) / len(parts)),
        "features_per_component": {"per_skill": per_skill,
                                   "mean": float(sum(per_skill.values()) / len(per_skill))},
        "relevant_fraction": relevance_fraction(tasks),
        "per_task": per_task,
    }

"""What every task declares: the :class:`Task` contract.

A task (one module per task, ManiSkill-style) is a :class:`Task` subclass that declares

- its ``skills`` in execution order (``("push_prep", "push")``),
- its three :class:`ObjectSet` (slots ``o1`` the held object, ``o2``, ``o3``),
- its ``affordance_parts``: per slot, the object's affordance-bearing parts, the ones the task's
  interactions touch (the paper's Fig. 6: a cup's bottom, a can's top, a screwdriver's tip), each
  the union of some catalogue part labels (:mod:`skillprior.sim.world.objects`). Every object
  also has the implicit part :data:`WHOLE` (all its points), always first: the *task parts* of a
  slot are ``(WHOLE, *affordance names)`` (:attr:`Task.task_part_names`), the same in every
  object set, so that a task's features line up across demos. A distractor has no affordance
  part: it is one part, the whole object,
- its ``rules``: per skill, one :class:`Goal` per translational component, a linear function of
  task-part features (:func:`pos`, :func:`size`) plus a constant. The rule's terms are the
  ground truth for feature relevance,
- how a demo starts (:meth:`Task.sample_layout`), the via points and timing of each skill
  (:meth:`Task.waypoints`), how objects move (:meth:`Task.move_objects`) and a success check
  (:meth:`Task.success`) that only needs object poses and hand poses, so that it can judge a
  learned skill's execution as well as a demonstration.

The features (:mod:`skillprior.sim.tasks.features`) are part boxes in the task frame; the rules
(:mod:`skillprior.sim.tasks.rules`) are linear in them; a rollout
(:mod:`skillprior.sim.tasks.rollouts`) is judged by bands (:mod:`skillprior.sim.tasks.outcomes`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import cached_property
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from skillprior.data.affordance import LabelledCloud, affordance_labels
from skillprior.names import SLOTS, WHOLE
from skillprior.sim.tasks.object_geometry import Geometry, place_pose
from skillprior.sim.tasks.object_sets import ObjectSet
from skillprior.sim.tasks.outcomes import Band, Success
from skillprior.sim.tasks.rollouts import Layout, Rollout, SkillContext, Waypoint
from skillprior.sim.tasks.rules import SkillRule


class Task:
    """Base class of the six tasks (see the module docstring for what a task declares)."""

    name: ClassVar[str]
    skills: ClassVar[tuple[str, ...]]
    object_sets: ClassVar[tuple[ObjectSet, ...]]
    affordance_parts: ClassVar[Mapping[str, Mapping[str, tuple[str, ...]]]] = MappingProxyType({})
    """slot → ordered {task part name: the catalogue part labels it unites}; a distractor's
    mapping is empty (or the slot absent). The parts of one slot are disjoint."""
    rules: ClassVar[Mapping[str, SkillRule]]
    contacts: ClassVar[Mapping[str, frozenset[tuple[str, str]]]] = MappingProxyType({})
    """skill → object pairs that may touch during it (the cup and the can it is put on)."""
    release_at_end: ClassVar[bool] = False
    """In PhysX: the hand lets go of o1 after the last skill (and the scene settles)."""
    pass_through: ClassVar[frozenset[tuple[str, str]]] = frozenset()
    """In PhysX: object pairs that do not collide (a blade through what it cuts)."""
    particles: ClassVar[int] = 0
    """In PhysX: small spheres spawned inside o1 at the start (what is poured)."""
    hollow: ClassVar[tuple[str, ...]] = ()
    """In PhysX: slots given a hollow shell instead of their solid hulls (a bottle)."""
    bands: ClassVar[Mapping[str, tuple[Band, ...]]] = MappingProxyType({})
    """skill → the bands of its check's terms (:meth:`success` for the last skill,
    :meth:`prep_check` for a prep skill), which the check judges with: its limits, stated once
    (read through :meth:`check_bands`)."""
    table_z: float = 0.65

    def __init__(self, table_z: float = 0.65) -> None:
        self.table_z = table_z

    # -- declarations --------------------------------------------------------------------------

    @cached_property
    def task_part_names(self) -> dict[str, tuple[str, ...]]:
        """Slot → its task parts ``(WHOLE, *affordance names)``: the feature parts, in order."""
        bad = sorted(set(self.affordance_parts) - set(SLOTS))
        if bad:
            raise ValueError(f"{self.name}: affordance_parts has unknown slots {bad}; "
                             f"slots: {SLOTS}")
        return {slot: (WHOLE, *self.affordance_parts.get(slot, {})) for slot in SLOTS}

    @property
    def part_names(self) -> dict[str, tuple[str, ...]]:
        """The task parts (:attr:`task_part_names`): what features and rules are written in."""
        return self.task_part_names

    def catalogue_part_names(self, object_set: int = 0) -> dict[str, tuple[str, ...]]:
        """Slot → the catalogue part names of object set ``object_set``'s objects."""
        return {slot: c.build().part_names for slot, c in self.object_sets[object_set].items()}

    def affordance_labels(self, slot: str, catalogue_part_names: Sequence[str],
                          gt_part: np.ndarray) -> np.ndarray:
        """(P,) int64: for points with catalogue labels ``gt_part`` (P,) (indices into
        ``catalogue_part_names``, −1 = unknown), the index ``i`` of the affordance part
        (``task_part_names[slot][i + 1]``) that contains the point, −1 for points in none.

        Raises ValueError for an unknown slot, an affordance label the object lacks, or labels
        outside [−1, len(catalogue_part_names)).
        """
        if slot not in SLOTS:
            raise ValueError(f"{self.name}: unknown slot {slot!r}; slots: {SLOTS}")
        return affordance_labels(self.affordance_parts.get(slot, {}), catalogue_part_names,
                                 gt_part, where=f"{self.name}/{slot}")

    def feature_parts(self, slot: str, parts: LabelledCloud) -> LabelledCloud:
        """``parts`` (catalogue labels) relabelled to the slot's affordance parts: labels index
        ``task_part_names[slot][1:]``, −1 for points in none (the whole is implicit)."""
        labels = self.affordance_labels(slot, parts.part_names, parts.labels)
        return LabelledCloud(parts.points, labels, self.task_part_names[slot][1:])

    def relevance(self) -> dict[str, dict[str, list[dict[str, Any]]]]:
        """skill → component → relevance terms (the ground truth)."""
        return {s: self.rules[s].relevance() for s in self.skills}

    def check(self) -> None:
        """Raise ValueError if the declarations are inconsistent."""
        if len(self.object_sets) != 3:
            raise ValueError(f"{self.name}: {len(self.object_sets)} object sets, expected 3")
        if set(self.rules) != set(self.skills):
            raise ValueError(f"{self.name}: rules for {sorted(self.rules)}, skills {self.skills}")
        if set(self.bands) != set(self.skills):
            raise ValueError(f"{self.name}: bands for {sorted(self.bands)}, skills {self.skills}")
        parts = self.task_part_names
        for slot, mapping in self.affordance_parts.items():
            seen: dict[str, str] = {}
            for name, labels in mapping.items():
                if not name or name == WHOLE:
                    raise ValueError(f"{self.name}/{slot}: bad affordance part name {name!r}")
                if not labels:
                    raise ValueError(f"{self.name}/{slot}: affordance part {name!r} unites no "
                                     "catalogue part")
                for label in labels:
                    if label in seen:
                        raise ValueError(f"{self.name}/{slot}: catalogue part {label!r} is in "
                                         f"both {seen[label]!r} and {name!r}")
                    seen[label] = name
            for k, objects in enumerate(self.object_sets):
                catalogue = dict(objects.items())[slot].build().part_names
                for name, labels in mapping.items():
                    missing = [x for x in labels if x not in catalogue]
                    if missing:
                        raise ValueError(f"{self.name}: object set {k} slot {slot} has no "
                                         f"catalogue part(s) {missing} for {name!r}")
                    if name in catalogue and tuple(labels) != (name,):
                        raise ValueError(f"{self.name}/{slot}: affordance part {name!r} "
                                         f"unites {labels}, but {name!r} is also a different "
                                         "catalogue part: rename one")
        for skill in self.skills:
            for comp, terms in self.rules[skill].relevance().items():
                for t in terms:
                    if t["part"] not in parts[t["object"]]:
                        raise ValueError(f"{self.name}/{skill}/{comp}: {t['object']} has no part "
                                         f"{t['part']!r} ({parts[t['object']]})")

    # -- behaviour (overridden by the tasks) ---------------------------------------------------

    def sample_layout(self, geometry: Mapping[str, Geometry], rng: np.random.Generator
                      ) -> Layout:
        raise NotImplementedError

    def waypoints(self, ctx: SkillContext, goal: np.ndarray, rng: np.random.Generator
                  ) -> list[Waypoint]:
        """The hand's way points for ``ctx.skill``; the last one is at ``goal`` (base_link)."""
        raise NotImplementedError

    def move_objects(self, ctx: SkillContext, hand: np.ndarray) -> dict[str, np.ndarray]:
        """Object poses (slot → (N, 4, 4)) while the hand follows ``hand`` (N, 4, 4) during
        ``ctx.skill``. Default: o1 moves rigidly with the hand, the others stay put."""
        n = len(hand)
        out = {slot: np.repeat(T[None], n, axis=0) for slot, T in ctx.poses.items()}
        out["o1"] = hand @ ctx.grasp
        return out

    def replay_objects(self, ctx: SkillContext, hand: np.ndarray) -> dict[str, np.ndarray]:
        """Object poses (slot → (N, 4, 4)) in the executor's kinematic replay of a skill
        (``execution.physics=false``), where no table pushes back. Default:
        :meth:`move_objects` (the demonstrator records those); a task whose skill turns the
        held object against the table overrides it (tilt)."""
        return self.move_objects(ctx, hand)

    def success(self, rollout: Rollout) -> Success:
        raise NotImplementedError

    def prep_check(self, skill: str, rollout: Rollout) -> Success:
        """Whether the prep skill ``skill`` left the scene ready for the skill after it (on the
        rollout up to its end; :meth:`success` judges the whole task after its last skill).
        Overridden by the tasks that have a prep skill; raises ValueError for any other."""
        raise ValueError(f"{self.name}: {skill!r} is not a prep skill of this task (skills "
                         f"{self.skills}; the last one is judged by success)")

    def check_bands(self, skill: str) -> tuple[Band, ...]:
        """The bands of ``skill``'s check (:attr:`bands`): the limits its terms state."""
        if skill not in self.skills:
            raise ValueError(f"{self.name}: unknown skill {skill!r}; skills: {self.skills}")
        if skill not in self.bands:
            raise ValueError(f"{self.name}: no bands declared for {skill!r}")
        return tuple(self.bands[skill])

    def judge(self, skill: str, rollout: Rollout) -> Success:
        """The check of ``skill``: :meth:`success` for the task's last skill, else
        :meth:`prep_check`."""
        if skill not in self.skills:
            raise ValueError(f"{self.name}: unknown skill {skill!r}; skills: {self.skills}")
        return self.success(rollout) if skill == self.skills[-1] else self.prep_check(skill,
                                                                                      rollout)

    # -- helpers -------------------------------------------------------------------------------

    def hand_start(self, rng: np.random.Generator, centre: Sequence[float],
                   spread: Sequence[float] = (0.03, 0.03, 0.03)) -> np.ndarray:
        """(3,) a start position for the hand near ``centre`` (uniform within ±spread)."""
        return np.asarray(centre, float) + rng.uniform(-1, 1, 3) * np.asarray(spread, float)

    def capture_pose(self, geometry: Geometry, rng: np.random.Generator) -> np.ndarray:
        """Where o1 stood on the table to be modelled by the head Kinect."""
        return place_pose(geometry.model, 0.72, 0.05, rng.uniform(-math.pi, math.pi),
                          self.table_z)

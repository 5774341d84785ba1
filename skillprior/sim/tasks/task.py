"""What every task declares: the :class:`Task` contract.

A task (one module per task, ManiSkill-style) is a :class:`Task` subclass that declares

- its ``skills`` in execution order (``("push_prep", "push")``),
- its :class:`ObjectSet` (one or more; slots ``o1`` the held object, then ``o2`` .. ``oK``,
  the same in every set: the six built-in tasks have three sets of ``o1``, ``o2``, ``o3``),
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
from skillprior.names import WHOLE, slot_index, slot_names
from skillprior.sim.tasks.object_geometry import Geometry, place_pose
from skillprior.sim.tasks.object_sets import ObjectSet
from skillprior.sim.tasks.outcomes import Band, Success
from skillprior.sim.tasks.rollouts import Layout, Rollout, SkillContext, Waypoint
from skillprior.sim.tasks.rules import SkillRule
from skillprior.sim.world.scene import MAX_OBJECTS


class Task:
    """Base class of every task, the six built-in ones and a user's (see the module docstring
    for what a task declares; a user's task is found by :mod:`skillprior.sim.tasks.registry`)."""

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
    def slots(self) -> tuple[str, ...]:
        """The task's object slots ``("o1", ..., "oK")``: those of its first object set (every
        set has the same, :meth:`check`)."""
        sets = getattr(type(self), "object_sets", ())
        if not sets:
            raise ValueError(f"{self.name}: no object sets declared (object_sets = (ObjectSet("
                             "o1=..., ...), ...))")
        return tuple(sets[0].slots)

    @cached_property
    def task_part_names(self) -> dict[str, tuple[str, ...]]:
        """Slot → its task parts ``(WHOLE, *affordance names)``: the feature parts, in order."""
        bad = sorted(set(self.affordance_parts) - set(self.slots))
        if bad:
            raise ValueError(f"{self.name}: affordance_parts has unknown slots {bad}; "
                             f"slots: {self.slots}")
        return {slot: (WHOLE, *self.affordance_parts.get(slot, {})) for slot in self.slots}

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
        if slot not in self.slots:
            raise ValueError(f"{self.name}: unknown slot {slot!r}; slots: {self.slots}")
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
        """Raise ValueError, naming the task and what is wrong, if the declarations are
        inconsistent: the class attributes, the object sets and their slots, the skills, rules
        and bands, the affordance parts and the overridden behaviour."""
        name = getattr(type(self), "name", None) or type(self).__qualname__
        cls = type(self)
        for attr in ("name", "skills", "object_sets", "rules"):
            if not hasattr(cls, attr):
                raise ValueError(f"{name}: no {attr!r} declared (a Task subclass sets name, "
                                 "skills, object_sets, rules and bands)")
        if isinstance(self.skills, str) or not self.skills:
            raise ValueError(f"{name}: the skill list is empty (skills = ('my_skill',) in "
                             "execution order)")
        if len(set(self.skills)) != len(self.skills):
            raise ValueError(f"{name}: skills {self.skills} name one skill twice")
        self._check_object_sets(name)
        self._check_behaviour(name)
        no_rule = [sk for sk in self.skills if sk not in self.rules]
        if no_rule:
            raise ValueError(f"{name}: skill(s) {no_rule} have no rule (rules = {{skill: "
                             "SkillRule(...)}})")
        extra = sorted(set(self.rules) - set(self.skills))
        if extra:
            raise ValueError(f"{name}: rules for {extra}, which are not skills {self.skills}")
        no_bands = [sk for sk in self.skills if sk not in self.bands]
        if no_bands:
            raise ValueError(f"{name}: no bands declared for skill(s) {no_bands} (bands = "
                             "{skill: (Band(...), ...)}: the limits its check judges with)")
        extra = sorted(set(self.bands) - set(self.skills))
        if extra:
            raise ValueError(f"{name}: bands for {extra}, which are not skills {self.skills}")
        parts = self.task_part_names
        for slot, mapping in self.affordance_parts.items():
            seen: dict[str, str] = {}
            for part, labels in mapping.items():
                if not part or part == WHOLE:
                    raise ValueError(f"{name}/{slot}: bad affordance part name {part!r}")
                if isinstance(labels, str) or not labels:
                    raise ValueError(f"{name}/{slot}: affordance part {part!r} must unite a "
                                     f"tuple of one or more part labels, got {labels!r}")
                for label in labels:
                    if label in seen:
                        raise ValueError(f"{name}/{slot}: part label {label!r} is in both "
                                         f"{seen[label]!r} and {part!r}")
                    seen[label] = part
            for k, objects in enumerate(self.object_sets):
                choice = getattr(objects, slot)
                catalogue = choice.build().part_names
                what = f"{choice.mesh} (labels {choice.labels})" if choice.is_mesh else \
                    f"catalogue object {choice.name!r}"
                for part, labels in mapping.items():
                    missing = [x for x in labels if x not in catalogue]
                    if missing:
                        raise ValueError(f"{name}: object set {k} slot {slot}: {what} has no "
                                         f"catalogue part (label) {missing} for the affordance "
                                         f"part {part!r}; its labels: {list(catalogue)}")
                    if part in catalogue and tuple(labels) != (part,):
                        raise ValueError(f"{name}/{slot}: affordance part {part!r} "
                                         f"unites {labels}, but {part!r} is also a different "
                                         "catalogue part: rename one")
        for skill in self.skills:
            for comp, terms in self.rules[skill].relevance().items():
                for t in terms:
                    if t["object"] not in parts:
                        raise ValueError(f"{name}/{skill}/{comp}: a rule term over the slot "
                                         f"{t['object']!r}, which the task does not have "
                                         f"(slots: {', '.join(self.slots)})")
                    if t["part"] not in parts[t["object"]]:
                        raise ValueError(f"{name}/{skill}/{comp}: a rule term over an unknown "
                                         f"part: {t['object']} has no part {t['part']!r} (its "
                                         f"parts: {parts[t['object']]}: whole, then its "
                                         "affordance_parts)")

    def _check_object_sets(self, name: str) -> None:
        sets = self.object_sets
        if isinstance(sets, ObjectSet) or not isinstance(sets, tuple | list) or not sets:
            raise ValueError(f"{name}: object_sets must be a non-empty tuple of ObjectSet, got "
                             f"{sets!r}")
        for k, objects in enumerate(sets):
            if not isinstance(objects, ObjectSet):
                raise ValueError(f"{name}: object set {k} is not an ObjectSet: {objects!r}")
            if "o1" not in objects.slots:
                raise ValueError(f"{name}: object set {k} has no held object (o1); its slots: "
                                 f"{', '.join(objects.slots)}")
            if objects.slots != slot_names(len(objects.slots)):
                gaps = sorted(set(slot_names(max(slot_index(s) for s in objects.slots) + 1))
                              - set(objects.slots), key=slot_index)
                raise ValueError(f"{name}: object set {k} skips slot(s) {gaps}; slots are o1 "
                                 f"(held), then o2 .. oK without gaps, got {objects.slots}")
            if len(objects.slots) > MAX_OBJECTS:
                raise ValueError(f"{name}: object set {k} has {len(objects.slots)} objects; a "
                                 f"scene holds at most {MAX_OBJECTS}")
            if objects.slots != sets[0].slots:
                raise ValueError(f"{name}: object sets 0 and {k} have different slots "
                                 f"({', '.join(sets[0].slots)} vs {', '.join(objects.slots)}); "
                                 "every object set must fill the same slots")

    def _check_behaviour(self, name: str) -> None:
        base = Task
        missing = [m for m in ("sample_layout", "waypoints", "success")
                   if getattr(type(self), m) is getattr(base, m)]
        if missing:
            hints = {"sample_layout": "where a demo starts", "waypoints": "the hand's way points "
                     "of each skill", "success": "the success check of the last skill"}
            raise ValueError(f"{name}: method(s) {missing} not overridden ("
                             + "; ".join(f"{m}: {hints[m]}" for m in missing) + ")")
        if len(self.skills) > 1 and type(self).prep_check is base.prep_check:
            raise ValueError(f"{name}: skills {self.skills[:-1]} come before the last skill, so "
                             "prep_check(skill, rollout) must be overridden to judge them")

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

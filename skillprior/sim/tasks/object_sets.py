"""A task's objects: catalogue objects in roles, three to a scene (slots o1, o2, o3)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from skillprior.sim.world.object_model import ObjectModel
from skillprior.sim.world.objects import make_object


@dataclass(frozen=True)
class ObjectChoice:
    """A catalogue object, optionally resized (``make_object`` keywords), in a role."""

    name: str
    role: str
    size: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""

    def build(self) -> ObjectModel:
        return make_object(self.name, **dict(self.size))

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "role": self.role, "size": dict(self.size),
                "label": self.label or self.name}


@dataclass(frozen=True)
class ObjectSet:
    """The three objects of a scene: ``o1`` (held), ``o2``, ``o3``."""

    o1: ObjectChoice
    o2: ObjectChoice
    o3: ObjectChoice

    def items(self) -> list[tuple[str, ObjectChoice]]:
        return [("o1", self.o1), ("o2", self.o2), ("o3", self.o3)]

    def describe(self) -> dict[str, dict[str, Any]]:
        return {slot: c.describe() for slot, c in self.items()}

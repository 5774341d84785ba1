"""A task's objects: catalogue objects or a user's meshes, in roles, one per slot of a scene.

A scene's slots are ``o1`` (the held object) and ``o2`` .. ``oK`` (the six built-in tasks:
``o2`` the object acted on, ``o3`` a distractor); every object set of a task has the same slots.

>>> ObjectSet(ObjectChoice("mug", "grasped"), ObjectChoice("can", "target"))   # o1, o2
>>> ObjectSet(o1=ObjectChoice("mug", "grasped"), o2=..., o3=..., o4=...)      # by slot
>>> ObjectChoice.from_mesh("meshes/block.obj", "meshes/block.json", "target",
...                        mass=0.2, friction=(0.8, 0.7))   # paths relative to this module
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from skillprior.names import slot_index
from skillprior.sim.world.object_model import ObjectModel
from skillprior.sim.world.objects import make_object
from skillprior.sim.world.user_meshes import load_object


@functools.lru_cache(maxsize=64)
def _mesh_model(mesh: str, labels: str, name: str, part_names: tuple[str, ...] | None,
                mass: float | None, friction: tuple[float, float] | None) -> ObjectModel:
    return load_object(mesh, labels, name=name, part_names=part_names, mass=mass,
                       friction=friction)


@dataclass(frozen=True)
class ObjectChoice:
    """An object in a role: a catalogue object, optionally resized (``make_object`` keywords),
    or a user's mesh with part labels (:meth:`from_mesh`; ``mesh`` and ``labels`` absolute
    paths, :func:`skillprior.sim.world.user_meshes.load_object`).

    ``mass`` (kg; a mesh's default: 500 kg/m³ × its volume) and ``friction`` ((static,
    dynamic); default: the world's, :data:`skillprior.sim.execute.physx_world.FRICTION`) are
    what PhysX execution gives the object; ``None`` keeps a catalogue object's own.
    """

    name: str
    role: str
    size: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""
    mesh: str = ""
    labels: str = ""
    part_names: tuple[str, ...] | None = None
    mass: float | None = None
    friction: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if bool(self.mesh) != bool(self.labels):
            raise ValueError(f"object {self.name!r}: a user mesh needs both mesh= and labels= "
                             f"(got mesh={self.mesh!r}, labels={self.labels!r})")
        if self.mesh and self.size:
            raise ValueError(f"object {self.name!r}: size= resizes catalogue objects only, not "
                             "a user's mesh")
        if self.friction is not None:
            f = tuple(float(x) for x in self.friction)
            if len(f) != 2 or not all(x >= 0 for x in f) or f[1] > f[0]:
                raise ValueError(f"object {self.name!r}: friction must be (static, dynamic) "
                                 f">= 0 with dynamic <= static, got {self.friction!r}")
            object.__setattr__(self, "friction", f)
        if self.mass is not None and not float(self.mass) > 0:
            raise ValueError(f"object {self.name!r}: mass must be positive (kg), got "
                             f"{self.mass!r}")
        if self.part_names is not None:
            object.__setattr__(self, "part_names", tuple(str(p) for p in self.part_names))

    @classmethod
    def from_mesh(cls, mesh: str | Path, labels: str | Path, role: str, *, name: str = "",
                  part_names: Sequence[str] | None = None, mass: float | None = None,
                  friction: tuple[float, float] | None = None, label: str = "",
                  relative_to: str | Path | None = None) -> ObjectChoice:
        """A user's mesh (any format trimesh reads) and its part labels (``.json``
        {part: [face indices]} or ``.npy`` one index per face, with ``part_names``).

        Relative paths are taken relative to ``relative_to`` (a file's directory, or a
        directory), by default to the file of the module that calls this (the task's module).
        The files must exist (FileNotFoundError naming the path otherwise).
        """
        if relative_to is None:
            caller = sys._getframe(1).f_globals.get("__file__")
            base = Path(caller).resolve().parent if caller else Path.cwd()
        else:
            base = Path(relative_to).resolve()
            base = base.parent if base.is_file() else base
        paths = []
        for what, p in (("mesh", mesh), ("labels", labels)):
            path = Path(p) if Path(p).is_absolute() else base / p
            if not path.is_file():
                raise FileNotFoundError(f"object {name or Path(mesh).stem!r}: {what} file "
                                        f"{path} does not exist")
            paths.append(str(path))
        return cls(name=name or Path(mesh).stem, role=role, label=label, mesh=paths[0],
                   labels=paths[1], part_names=None if part_names is None else tuple(part_names),
                   mass=mass, friction=friction)

    @property
    def is_mesh(self) -> bool:
        """Whether this is a user's mesh (not a catalogue object)."""
        return bool(self.mesh)

    def build(self) -> ObjectModel:
        """The object's model (a user mesh's is loaded once and shared)."""
        if self.mesh:
            return _mesh_model(self.mesh, self.labels, self.name, self.part_names,
                               None if self.mass is None else float(self.mass), self.friction)
        model = make_object(self.name, **dict(self.size))
        if self.mass is None and self.friction is None:
            return model
        return replace(model, mass=model.mass if self.mass is None else float(self.mass),
                       friction=self.friction if self.friction is not None else model.friction)

    def describe(self) -> dict[str, Any]:
        out = {"name": self.name, "role": self.role, "size": dict(self.size),
               "label": self.label or self.name}
        if self.mesh:
            out.update(mesh=self.mesh, labels=self.labels)
        if self.mass is not None:
            out["mass"] = float(self.mass)
        if self.friction is not None:
            out["friction"] = list(self.friction)
        return out


class ObjectSet:
    """The objects of one scene, by slot: ``o1`` (held) then ``o2`` .. ``oK``.

    ``ObjectSet(a, b, c)`` fills ``o1``, ``o2``, ``o3`` in order; keywords name slots
    (``ObjectSet(a, o2=b)``). ``objects.o2`` / ``getattr(objects, slot)`` read one;
    :meth:`items` lists them in slot order. Which slots a task needs is checked by
    :meth:`Task.check` (``o1`` present, the same slots in every set, no gaps).
    """

    __slots__ = ("_choices",)

    def __init__(self, *objects: ObjectChoice, **by_slot: ObjectChoice) -> None:
        choices = {f"o{k + 1}": c for k, c in enumerate(objects)}
        for slot, c in by_slot.items():
            slot_index(slot)  # ValueError for a name that is not a slot
            if slot in choices:
                raise ValueError(f"object set: slot {slot} given twice")
            choices[slot] = c
        for slot, c in choices.items():
            if not isinstance(c, ObjectChoice):
                raise TypeError(f"object set: {slot} must be an ObjectChoice, got {c!r}")
        if not choices:
            raise ValueError("object set: expected at least one object (o1, the held object)")
        ordered = dict(sorted(choices.items(), key=lambda kv: slot_index(kv[0])))
        object.__setattr__(self, "_choices", ordered)

    def __setattr__(self, name, value):
        raise AttributeError("ObjectSet is immutable")

    def __getattr__(self, slot: str) -> ObjectChoice:
        try:
            return object.__getattribute__(self, "_choices")[slot]
        except KeyError:
            raise AttributeError(f"object set has no slot {slot!r} (slots: "
                                 f"{', '.join(self._choices)})") from None

    @property
    def slots(self) -> tuple[str, ...]:
        """The slots, in order."""
        return tuple(self._choices)

    def items(self) -> list[tuple[str, ObjectChoice]]:
        return list(self._choices.items())

    def __iter__(self) -> Iterator[ObjectChoice]:
        return iter(self._choices.values())

    def __len__(self) -> int:
        return len(self._choices)

    def __eq__(self, other) -> bool:
        return isinstance(other, ObjectSet) and self.items() == other.items()

    def __hash__(self) -> int:
        return hash(tuple((slot, c.name, c.mesh) for slot, c in self.items()))

    def __repr__(self) -> str:
        return "ObjectSet(" + ", ".join(f"{s}={c!r}" for s, c in self.items()) + ")"

    def __reduce__(self):
        return (_object_set, (tuple(self.items()),))

    def replace(self, **by_slot: ObjectChoice) -> ObjectSet:
        """This set with the objects of some slots replaced (or slots added)."""
        return ObjectSet(**{**self._choices, **by_slot})

    def describe(self) -> dict[str, dict[str, Any]]:
        return {slot: c.describe() for slot, c in self.items()}


def _object_set(items: tuple[tuple[str, ObjectChoice], ...]) -> ObjectSet:
    return ObjectSet(**dict(items))

"""Contact events of a PhysX scene: who touched whom, when first, how hard.

SAPIEN's ``scene.get_contacts()`` lists every pair of shapes whose distance is within the
contact offset (1 cm), touching or not. A pair *touches* when its summed impulse over the
step exceeds ``impulse`` (N·s) or one of its points penetrates (separation < 0). Bodies are
classified by what they are:

- ``robot``: a PR2 link (``PhysxArticulationLinkComponent``; its name is the link's),
- ``table``, ``ground``: the static environment,
- ``sphere``: a poured particle (entity name ``sphere_<i>``),
- ``object``: anything else with a name (the scene's objects, by name).

:class:`ContactLog` keeps one :class:`ContactEvent` per (kind, body, body): first and last time,
the number of control steps it touched in, and the largest summed impulse. Pairs among the
robot's own links and pairs with a particle are not logged (the particles' own counts say where
they went).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

ORDER = ("robot", "object", "sphere", "table", "ground")
"""A pair's kind is its two classes in this order joined by ``-``: ``robot-table``, ..."""
IMPULSE_MIN = 1e-5
"""N·s over one physics step: 5 mN at 500 Hz, well below a 10 g object resting (0.2 mN·s)."""


def classify(body) -> tuple[str, str]:
    """(class, name) of a PhysX body component (see the module docstring)."""
    import sapien

    if isinstance(body, sapien.physx.PhysxArticulationLinkComponent):
        return "robot", body.name
    name = body.entity.name if body.entity is not None else ""
    if name in ("table", "ground"):
        return name, name
    if name.startswith("sphere_"):
        return "sphere", name
    return "object", name


@dataclass
class ContactEvent:
    """One touching pair over a run (times in s from the runner's start)."""

    kind: str  # e.g. "robot-table"
    a: str  # the first body's name (a link's name for the robot)
    b: str
    first_t: float
    last_t: float
    steps: int
    max_impulse: float  # N·s, summed over the pair's points in one physics step
    min_separation: float  # m (negative: penetration)

    def as_dict(self) -> dict:
        return asdict(self)


class ContactLog:
    """Accumulates :class:`ContactEvent` from ``scene.get_contacts()`` calls."""

    def __init__(self, impulse: float = IMPULSE_MIN) -> None:
        self.impulse = float(impulse)
        self.events: dict[tuple[str, str, str], ContactEvent] = {}
        self.calls = 0
        # body component -> classify(body): the cache holds the component's Python object, so
        # it stays alive and pybind11 hands back that same object for it (no id is reused)
        self._classes: dict = {}

    def _classify(self, body) -> tuple[str, str]:
        out = self._classes.get(body)
        if out is None:
            out = self._classes[body] = classify(body)
        return out

    def record(self, contacts, t: float) -> list[ContactEvent]:
        """Log the touching pairs of one ``get_contacts()`` result at time ``t``; the events
        that touched now (new or continuing)."""
        self.calls += 1
        now = {}
        for c in contacts:
            b0, b1 = c.bodies
            (ca, na), (cb, nb) = self._classify(b0), self._classify(b1)
            if "sphere" in (ca, cb) or (ca == cb == "robot"):
                continue
            imp = 0.0
            sep = np.inf
            for p in c.points:
                v = p.impulse  # |v| as np.linalg.norm computes it (sqrt of the dot), cheaper
                imp += float(np.sqrt(v.dot(v)))
                sep = min(sep, float(p.separation))
            if not (imp > self.impulse or sep < 0.0):
                continue
            if ORDER.index(ca) > ORDER.index(cb) or (ca == cb and na > nb):
                (ca, na), (cb, nb) = (cb, nb), (ca, na)
            key = (f"{ca}-{cb}", na, nb)
            ev = now.get(key)
            if ev is None:  # several shape pairs of one body pair: one event
                ev = now[key] = ContactEvent(key[0], na, nb, t, t, 1, imp, sep)
            else:
                ev.max_impulse += imp
                ev.min_separation = min(ev.min_separation, sep)
        for key, ev in now.items():
            old = self.events.get(key)
            if old is None:
                self.events[key] = ev
            else:
                old.last_t = t
                old.steps += 1
                old.max_impulse = max(old.max_impulse, ev.max_impulse)
                old.min_separation = min(old.min_separation, ev.min_separation)
        return list(now.values())

    def of_kind(self, *kinds: str) -> list[ContactEvent]:
        """Events of the given kinds (``"robot-table"``, ...), earliest first."""
        return sorted((e for e in self.events.values() if e.kind in kinds),
                      key=lambda e: e.first_t)

    def between(self, a: str, b: str) -> ContactEvent | None:
        """The event of bodies named ``a`` and ``b`` (either order), or None."""
        for ev in self.events.values():
            if {ev.a, ev.b} == {a, b}:
                return ev
        return None

    def as_list(self) -> list[dict]:
        return [e.as_dict() for e in sorted(self.events.values(), key=lambda e: e.first_t)]

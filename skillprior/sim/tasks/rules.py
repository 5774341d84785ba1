"""Relevance rules: linear expressions in task-part features, one :class:`Goal` per component.

A rule says, per translational component c of a skill,
``goal_c = Σ coef · feature + offset + noise``, with the features the task frame's part features
(:mod:`skillprior.sim.tasks.features`); its terms are the ground truth for feature relevance.
Rules are built from :class:`Linear` expressions::

    Goal(pos("o2", "top", "z") - pos("o1", "bottom", "z") + 0.003)
    Goal(0.6 * size("o2", WHOLE, "x"))
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from skillprior.names import AXES, KINDS, slot_index
from skillprior.sim.tasks.features import FeatureKey

if TYPE_CHECKING:
    from skillprior.sim.tasks.features import PartFeatures

DEFAULT_GOAL_NOISE = 0.003
"""Standard deviation (m) of the teacher's error on each goal component (a few mm)."""
NOISE_CLIP = 2.5
"""Goal noise is a normal draw clipped at this many standard deviations (so it is bounded)."""



@dataclass(frozen=True)
class Linear:
    """``Σ coef · feature + const`` over part features; supports +, −, and scaling by numbers."""

    coefs: Mapping[FeatureKey, float] = field(default_factory=dict)
    const: float = 0.0

    def __post_init__(self) -> None:
        clean = {}
        for key, c in self.coefs.items():
            obj, part, kind, axis = key
            try:
                slot_index(obj)
            except ValueError:
                raise ValueError(f"bad feature key {key!r}: {obj!r} is not a slot (o1, o2, "
                                 "...)") from None
            if kind not in KINDS or axis not in AXES or not part:
                raise ValueError(f"bad feature key {key!r}: expected (slot, part, kind in "
                                 f"{KINDS}, axis in {AXES})")
            if abs(c) > 1e-12:
                clean[key] = float(c)
        object.__setattr__(self, "coefs", MappingProxyType(dict(sorted(clean.items()))))
        object.__setattr__(self, "const", float(self.const))

    def _combine(self, other: Linear | float, sign: float) -> Linear:
        if isinstance(other, Linear):
            coefs = dict(self.coefs)
            for k, c in other.coefs.items():
                coefs[k] = coefs.get(k, 0.0) + sign * c
            return Linear(coefs, self.const + sign * other.const)
        if isinstance(other, int | float):
            return Linear(self.coefs, self.const + sign * float(other))
        return NotImplemented

    def __add__(self, other):
        return self._combine(other, 1.0)

    __radd__ = __add__

    def __sub__(self, other):
        return self._combine(other, -1.0)

    def __rsub__(self, other):
        return (-self)._combine(other, 1.0)

    def __neg__(self) -> Linear:
        return self * -1.0

    def __mul__(self, k):
        if not isinstance(k, int | float):
            return NotImplemented
        return Linear({key: k * c for key, c in self.coefs.items()}, k * self.const)

    __rmul__ = __mul__

    def __call__(self, features: PartFeatures) -> float:
        """The expression's value for the given task-frame features."""
        return self.const + sum(c * features.value(k) for k, c in self.coefs.items())

    def terms(self) -> list[dict[str, Any]]:
        """The relevance terms: ``[{"object", "part", "kind", "axis", "coef"}, ...]``."""
        return [
            {"object": o, "part": p, "kind": k, "axis": a, "coef": c}
            for (o, p, k, a), c in self.coefs.items()
        ]

    def __str__(self) -> str:
        out = []
        for (o, p, k, a), c in self.coefs.items():
            name = f"{k}({o}.{p}.{a})"
            coef = "" if abs(abs(c) - 1) < 1e-12 else f"{abs(c):.3g}·"
            out.append(("− " if c < 0 else "+ ") + coef + name)
        if self.const or not out:
            out.append(("− " if self.const < 0 else "+ ") + f"{abs(self.const):.3g}")
        text = " ".join(out)
        return text[2:] if text.startswith("+ ") else "−" + text[2:]


def pos(obj: str, part: str, axis: str) -> Linear:
    """The position feature: ``part``'s box centre along ``axis``, relative to the hand."""
    return Linear({(obj, part, "pos", axis): 1.0})


def size(obj: str, part: str, axis: str) -> Linear:
    """The length feature: ``part``'s box extent along ``axis``."""
    return Linear({(obj, part, "len", axis): 1.0})


ZERO = Linear()


@dataclass(frozen=True)
class Goal:
    """The rule of one translational component of one skill.

    ``expr``: the hand's displacement over the skill as a function of part features (its terms
    are the relevant features). ``noise``: standard deviation of the teacher's error (m), a normal
    draw clipped at :data:`NOISE_CLIP` sd. ``spread``: half-width (m) of an extra uniform random
    term that no feature explains (e.g. a random push distance).
    """

    expr: Linear = ZERO
    noise: float = DEFAULT_GOAL_NOISE
    spread: float = 0.0

    @property
    def bound(self) -> float:
        """The largest deviation of a demonstrated goal from ``expr`` (m)."""
        return NOISE_CLIP * self.noise + self.spread

    def sample_error(self, rng: np.random.Generator) -> float:
        e = float(np.clip(rng.normal(0.0, 1.0), -NOISE_CLIP, NOISE_CLIP)) * self.noise
        if self.spread:
            e += float(rng.uniform(-self.spread, self.spread))
        return e


@dataclass(frozen=True)
class SkillRule:
    """One :class:`Goal` per translational component (x, y, z) of a skill."""

    x: Goal = field(default_factory=Goal)
    y: Goal = field(default_factory=Goal)
    z: Goal = field(default_factory=Goal)

    def goals(self) -> tuple[Goal, Goal, Goal]:
        return (self.x, self.y, self.z)

    def mean(self, features: PartFeatures) -> np.ndarray:
        """(3,) the rule's noise-free hand displacement in the task frame."""
        return np.array([g.expr(features) for g in self.goals()])

    def sample(self, features: PartFeatures, rng: np.random.Generator) -> np.ndarray:
        """(3,) a demonstrated displacement: the rule plus the teacher's error."""
        return self.mean(features) + np.array([g.sample_error(rng) for g in self.goals()])

    def relevance(self) -> dict[str, list[dict[str, Any]]]:
        """``{"x": terms, "y": terms, "z": terms}`` (the dataset's relevance layout)."""
        return {a: g.expr.terms() for a, g in zip(AXES, self.goals(), strict=True)}

    def describe(self) -> dict[str, dict[str, Any]]:
        """JSON-able full rule: terms, offset, noise sd and spread per component."""
        return {
            a: {"terms": g.expr.terms(), "offset": g.expr.const, "noise_sd": g.noise,
                "spread": g.spread, "bound": g.bound, "formula": str(g.expr)}
            for a, g in zip(AXES, self.goals(), strict=True)
        }

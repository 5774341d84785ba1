"""How a task judges a rollout: a :class:`Success` verdict and the :class:`Band` of each term."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

POSITION_TOLERANCE = 0.02
"""m: how far a part may end from where the task's purpose puts it, in the success and prep
checks that compare such positions (tilt's pivot edge, wipe's sponge at the surface's ends). The
paper (Sec. V-D) counts prep skills that stopped "a couple of centimeters" short of contact as
failures, so an error of 2 cm or more fails. Fixed from that sentence, not from any run."""
MIN_STROKE_FRACTION = 0.5
"""The share of a task's nominal stroke a skill must cover (wipe's travel along the surface,
cut's draw-back while the blade is in the object): half of it, or the stroke did not happen."""


@dataclass
class Success:
    """A success check's verdict, the numbers it was based on and the names of its terms that
    failed (``failed``; empty where the check does not name them)."""

    ok: bool
    details: dict[str, float] = field(default_factory=dict)
    failed: tuple[str, ...] = ()

    @classmethod
    def of(cls, terms: Mapping[str, bool], details: Mapping[str, float] | None = None
           ) -> Success:
        """ok = every term holds; ``failed`` = the names of those that do not (in order)."""
        failed = tuple(name for name, holds in terms.items() if not holds)
        return cls(not failed, dict(details or {}), failed)

    def __bool__(self) -> bool:
        return self.ok


BAND_UNITS = ("length", "angle", "fraction", "flag", "count")
"""What a :class:`Band`'s number measures (the refinement's reward scales each differently)."""


@dataclass(frozen=True)
class Ref:
    """A band edge the check computes per rollout: ``scale · details[detail] + offset`` (e.g.
    the bowl's radius less 5 mm)."""

    detail: str
    scale: float = 1.0
    offset: float = 0.0

    def value(self, details: Mapping[str, float]) -> float:
        """The edge for one check's ``details``; KeyError naming the missing detail."""
        if self.detail not in details:
            raise KeyError(f"band edge: the details have no {self.detail!r} "
                           f"(they have {sorted(details)})")
        return self.scale * float(details[self.detail]) + self.offset


Bound = float | Ref
"""A band edge: a number, or a :class:`Ref` to the check's details."""


@dataclass(frozen=True)
class Band:
    """One term of a success or prep check: where the number ``details[detail]`` must lie.

    ``term``: the term's name (the key in :meth:`Success.of`'s terms; ``detail`` defaults to
    it). Either an interval, ``low <= value <= high`` (either edge None: open), or, with
    ``centre`` and ``tol``, ``|value − centre| <= tol``; ``strict``: ``<`` instead of ``<=``.
    ``unit``: one of :data:`BAND_UNITS`; a flag is a 0/1 number with ``low = 0.5``. The tasks
    declare their checks' bands (:attr:`Task.bands`) and their checks judge with them
    (:func:`band_terms`), so a limit is written once.
    """

    term: str
    low: Bound | None = None
    high: Bound | None = None
    unit: str = "length"
    strict: bool = False
    quantity: str | None = None
    centre: Bound | None = None
    tol: Bound | None = None

    def __post_init__(self) -> None:
        if self.unit not in BAND_UNITS:
            raise ValueError(f"band {self.term!r}: unit must be one of {BAND_UNITS}, got "
                             f"{self.unit!r}")
        if (self.centre is None) != (self.tol is None):
            raise ValueError(f"band {self.term!r}: centre and tol go together")
        if self.centre is not None and (self.low is not None or self.high is not None):
            raise ValueError(f"band {self.term!r}: either low/high or centre/tol, not both")
        if self.centre is None and self.low is None and self.high is None:
            raise ValueError(f"band {self.term!r}: no edge (give low, high or centre/tol)")

    @property
    def detail(self) -> str:
        """The name of the number in the check's details."""
        return self.quantity or self.term

    def edges(self, details: Mapping[str, float]) -> tuple[float | None, float | None]:
        """(low, high) for one check's ``details`` (None: open; a centre/tol band gives
        ``centre ∓ tol``); KeyError if an edge's detail is missing."""
        if self.centre is not None:
            c, t = _bound(self.centre, details), _bound(self.tol, details)
            return c - t, c + t
        return (None if self.low is None else _bound(self.low, details),
                None if self.high is None else _bound(self.high, details))

    def holds(self, details: Mapping[str, float]) -> bool:
        """Whether ``details[detail]`` lies in the band (the check's term)."""
        if self.detail not in details:
            raise KeyError(f"band {self.term!r}: the details have no {self.detail!r} "
                           f"(they have {sorted(details)})")
        v = float(details[self.detail])
        if self.centre is not None:
            d, t = abs(v - _bound(self.centre, details)), _bound(self.tol, details)
            return bool(d < t if self.strict else d <= t)
        low, high = self.edges(details)
        if self.strict:
            return bool((low is None or v > low) and (high is None or v < high))
        return bool((low is None or v >= low) and (high is None or v <= high))


def _bound(bound: Bound, details: Mapping[str, float]) -> float:
    return bound.value(details) if isinstance(bound, Ref) else float(bound)


def band_terms(bands: Sequence[Band], details: Mapping[str, float],
               only: Sequence[str] | None = None) -> dict[str, bool]:
    """term → :meth:`Band.holds`, in the bands' order, for the bands whose number is in
    ``details`` (or, with ``only``, for exactly those terms, in that order: KeyError for a term
    that has no band)."""
    if only is None:
        return {b.term: b.holds(details) for b in bands if b.detail in details}
    by_term = {b.term: b for b in bands}
    missing = [t for t in only if t not in by_term]
    if missing:
        raise KeyError(f"no band for term(s) {missing}; bands: {list(by_term)}")
    return {t: by_term[t].holds(details) for t in only}

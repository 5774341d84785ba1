"""The names every stage shares: axes, feature kinds, object slots, parts, and feature names.

A feature's name is ``f"{kind}_o{obj}_p{part}_{axis}"`` (1-based object and part): the position
(``pos``) or size (``len``) along one axis of one part's bounding box in the task frame.
:func:`feature_name` writes it and :func:`parse_feature_name` reads it back.
"""

from __future__ import annotations

import hashlib
import re
from typing import NamedTuple

AXES = ("x", "y", "z")
"""The task frame's axes, in order."""
COMPONENTS = AXES
"""A skill's translational components (the hand's x, y, z), in order."""
KINDS = ("pos", "len")
"""The two kinds of object feature: a part box's centre and its size."""
FEATURES_PER_PART = len(KINDS) * len(AXES)
"""Object features per part: pos x, y, z, then len x, y, z."""
SLOTS = ("o1", "o2", "o3")
"""The six built-in tasks' object slots: the held object, the object acted on, the distractor
(a task may declare any number of slots, :func:`slot_names`)."""
WHOLE = "whole"
"""The part that stands for the whole object (every object's first feature part)."""

_SLOT = re.compile(r"^o([1-9][0-9]*)$")


def slot_names(n: int) -> tuple[str, ...]:
    """The first ``n`` (>= 1) object slots ``("o1", ..., f"o{n}")``; ``o1`` is the held object."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"slots: expected an integer number >= 1, got {n!r}")
    return tuple(f"o{k}" for k in range(1, n + 1))


def slot_index(slot: str) -> int:
    """The 0-based index of ``slot`` (``"o3"`` → 2); ValueError for a name that is not a slot."""
    m = _SLOT.match(slot) if isinstance(slot, str) else None
    if m is None:
        raise ValueError(f"slot: expected 'o<k>' (k >= 1), got {slot!r}")
    return int(m[1]) - 1


def name_key(name: str) -> int:
    """A stable 32-bit key of a name: the first 4 bytes of the SHA-256 of its UTF-8 encoding,
    big-endian (what the random streams of a task are keyed by, whatever its position in a
    list)."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"name: expected a non-empty string, got {name!r}")
    return int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:4], "big")


_NAME = re.compile(r"^(pos|len)_o([1-9][0-9]*)_p([1-9][0-9]*)_([xyz])$")


class FeatureName(NamedTuple):
    """A parsed feature name: ``kind`` (:data:`KINDS`), 1-based ``obj`` and ``part``, ``axis``."""

    kind: str
    obj: int
    part: int
    axis: str


def feature_name(kind: str, obj: int, part: int, axis: str) -> str:
    """``f"{kind}_o{obj}_p{part}_{axis}"`` with 1-based ``obj`` and ``part``."""
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    if axis not in AXES:
        raise ValueError(f"axis: expected one of {AXES}, got {axis!r}")
    return f"{kind}_o{obj}_p{part}_{axis}"


def parse_feature_name(name: str) -> FeatureName:
    """The inverse of :func:`feature_name`; ValueError for a name it does not write."""
    m = _NAME.match(name)
    if m is None:
        raise ValueError(f"feature name: expected '<pos|len>_o<k>_p<i>_<x|y|z>' (k, i >= 1), "
                         f"got {name!r}")
    return FeatureName(m[1], int(m[2]), int(m[3]), m[4])

"""The names every stage shares: axes, feature kinds, object slots, parts, and feature names.

A feature's name is ``f"{kind}_o{obj}_p{part}_{axis}"`` (1-based object and part): the position
(``pos``) or size (``len``) along one axis of one part's bounding box in the task frame.
:func:`feature_name` writes it and :func:`parse_feature_name` reads it back.
"""

from __future__ import annotations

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
"""A task's object slots: the held object, the object acted on, the distractor."""
WHOLE = "whole"
"""The part that stands for the whole object (every object's first feature part)."""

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

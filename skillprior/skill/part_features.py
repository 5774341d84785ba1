"""A skill's input features from part point clouds: numpy only.

This module is shipped beside every exported skill as ``skill_features.py``
(:func:`skillprior.skill.export.export_skill`): a controller without skillprior computes the
program's ``features`` input with it, in the skill's input order, from its own perception::

    import json, numpy as np
    from skill_features import skill_features
    phi = skill_features(info["features"], hand, parts)   # (M,) float64

``parts``: object ("o1", "o2", ...) → its parts' points in ``base_link`` (m), a list whose
entry i − 1 is part i: part 1 the whole object (all its points), then the object's labelled
parts in the skill's order (``features[j]["part"]``). ``hand``: (3,) the hand's (tool frame's)
position in ``base_link`` at the skill's start. Each feature is one axis of the axis-aligned
bounding box of a part's points in the task frame (base_link's axes, origin at the hand):
``pos`` the box centre minus the hand, ``len`` the box extent (max − min).
"""

import numpy as np

AXES = ("x", "y", "z")


def part_box(points):
    """Centre (3,) and extent (3,) of the axis-aligned box of ``points`` (P, 3), P >= 1."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        raise ValueError("a part without points has no box")
    lo, hi = points.min(axis=0), points.max(axis=0)
    return (lo + hi) / 2, hi - lo


def labelled_parts(points, labels, n_parts):
    """[whole, part 2, ..., part n_parts + 1] of one object: ``points`` (P, 3) in base_link and
    ``labels`` (P,) ints, −1 = no labelled part, else 0 ... n_parts − 1 (label g is part g + 2)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    labels = np.asarray(labels).reshape(-1)
    return [points, *(points[labels == g] for g in range(int(n_parts)))]


def skill_features(features, hand, parts):
    """The features (M,) float64 described by ``features`` (skill.json's list, in input order)
    for ``hand`` (3,) and ``parts`` (object → list of (P, 3) point arrays; see the module)."""
    hand = np.asarray(hand, dtype=np.float64).reshape(3)
    boxes = {}
    out = np.empty(len(features), dtype=np.float64)
    for j, f in enumerate(features):
        key = (f["object"], int(f["part"]["index"]))
        if key not in boxes:
            try:
                points = parts[key[0]][key[1] - 1]
            except (KeyError, IndexError) as err:
                raise ValueError(f"feature {f['name']}: no points for part {key[1]} of "
                                 f"{key[0]}") from err
            boxes[key] = part_box(points)
        centre, extent = boxes[key]
        a = AXES.index(f["axis"])
        if f["kind"] == "pos":
            out[j] = (centre - hand)[a]
        elif f["kind"] == "len":
            out[j] = extent[a]
        else:
            raise ValueError(f"feature {f['name']}: unknown kind {f['kind']!r}")
    return out

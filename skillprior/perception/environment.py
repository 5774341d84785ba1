"""The static environment (the table) as an interaction partner that gets no parts itself.

Kroemer & Sukhatme (Sec. V-A, Fig. 5e) find the box's "supporting surface at the end" of the
tilting task: the face that the box comes to rest on, which touches the table, not another
object. The table is no tracked object (it has no model, pose or parts), but its surface is known
in ``base_link``; `skillprior.perception.parts.extract_parts` takes such static surfaces as
``environment=`` clouds with normals, tests every object against them like against another
object (2 cm, normals' inner product below -0.5) and gives parts only to the objects.

A task file records its static environment in ``TaskData.attrs["environment"]`` (written by
`skillprior.sim.teach.generate`), name -> description, in ``base_link`` metres::

    {"table": {"shape": "box", "frame": "base_link",
               "centre": [x, y, z], "size": [lx, ly, lz],
               "faces": ["+z", "-x", "+x", "-y", "+y"]}}

(an axis-aligned box; ``faces`` names the faces that are surfaces, outward normal along the named
axis and sign; a table's bottom stands on the floor and is left out).

API
---
* ``box_surface(centre, size, faces=..., spacing=0.005) -> (points (Q, 3), normals (Q, 3))``:
  a grid of points on the named faces of an axis-aligned box, with their outward unit normals.
* ``environment_clouds(spec, spacing=0.005) -> {name: {"points", "normals"}}``: the clouds of
  an ``attrs["environment"]`` description (an empty dict for None). Unknown shapes, bad sizes or
  face names raise ``ValueError``.

The grid spacing defaults to the objects' voxel size (5 mm), so a contact with the table looks
like one with an object model. `extract_parts` crops the clouds to the reach of the demo's
objects, so a whole table costs little.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["FACES", "box_surface", "environment_clouds"]

FACES = ("+x", "-x", "+y", "-y", "+z", "-z")
"""Face names of an axis-aligned box: the axis and sign of the outward normal."""


def box_surface(centre: Sequence[float], size: Sequence[float],
                faces: Sequence[str] = ("+z", "-x", "+x", "-y", "+y"),
                spacing: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """Points on the ``faces`` of the axis-aligned box (``centre``, ``size``), on a regular
    grid of about ``spacing`` (each face's edges included), with outward unit normals."""
    c = np.asarray(centre, np.float64).reshape(-1)
    sz = np.asarray(size, np.float64).reshape(-1)
    if c.shape != (3,) or sz.shape != (3,) or not np.all(np.isfinite(c)) \
            or not np.all(np.isfinite(sz)) or np.any(sz <= 0):
        raise ValueError(f"a box needs a finite centre (3,) and a positive size (3,), got "
                         f"{c.tolist()} and {sz.tolist()}")
    if not spacing > 0:
        raise ValueError(f"spacing must be positive, got {spacing}")
    pts, nrm = [], []
    for face in faces:
        if face not in FACES:
            raise ValueError(f"unknown face {face!r}; faces are {FACES}")
        axis, sign = "xyz".index(face[1]), 1.0 if face[0] == "+" else -1.0
        u, v = [a for a in range(3) if a != axis]
        gu = np.linspace(-sz[u] / 2, sz[u] / 2, max(2, int(np.ceil(sz[u] / spacing)) + 1))
        gv = np.linspace(-sz[v] / 2, sz[v] / 2, max(2, int(np.ceil(sz[v] / spacing)) + 1))
        mu, mv = np.meshgrid(gu, gv, indexing="ij")
        p = np.zeros((mu.size, 3))
        p[:, u], p[:, v], p[:, axis] = mu.ravel(), mv.ravel(), sign * sz[axis] / 2
        n = np.zeros((mu.size, 3))
        n[:, axis] = sign
        pts.append(p + c)
        nrm.append(n)
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate(pts), np.concatenate(nrm)


def environment_clouds(spec: Mapping[str, Any] | None, spacing: float = 0.005
                       ) -> dict[str, dict[str, np.ndarray]]:
    """The static clouds (``base_link``) of a task file's ``attrs["environment"]``."""
    if spec is None:
        return {}
    if not isinstance(spec, Mapping):
        raise ValueError(f"environment must be a mapping name -> description, got "
                         f"{type(spec).__name__}")
    out = {}
    for name, d in spec.items():
        if not isinstance(d, Mapping):
            raise ValueError(f"environment {name!r}: expected a mapping, got {d!r}")
        frame = d.get("frame", "base_link")
        if frame != "base_link":
            raise ValueError(f"environment {name!r}: frame {frame!r}, expected 'base_link'")
        if d.get("shape") != "box":
            raise ValueError(f"environment {name!r}: unknown shape {d.get('shape')!r} "
                             "(known: 'box')")
        faces = d.get("faces", ("+z", "-x", "+x", "-y", "+y"))
        points, normals = box_surface(d["centre"], d["size"], faces, spacing)
        out[str(name)] = {"points": points, "normals": normals}
    return out

"""A user's mesh with a part-label file, as an :class:`ObjectModel`.

``load_object(mesh_path, part_label_path)`` reads any mesh trimesh can read (PLY/OBJ/STL/OFF/GLB;
faces are kept in file order) and a part-label file, either

* ``.json``: ``{"part name": [face index, ...], ...}``, every face listed exactly once, or
* ``.npy``: an integer array of shape ``(n_faces,)``, one part index per face, with the names
  passed as ``part_names=`` (default ``part_0``, ``part_1``, ...).

``save_object`` writes both files; mismatched face counts and unknown formats raise ``ValueError``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import trimesh

from skillprior.sim.world.object_model import ObjectModel

_LABEL_FORMATS = ".json ({part name: [face indices]}) or .npy (one integer part index per face)"


def load_object(mesh_path: str | Path, part_label_path: str | Path, *, name: str | None = None,
                part_names: Sequence[str] | None = None, mass: float | None = None,
                density: float = 500.0, friction: tuple[float, float] | None = None
                ) -> ObjectModel:
    """Load a user's mesh and its per-face part labels (formats in the module docstring).

    Faces are kept in file order, so face ``i`` of the file carries label ``i``. ``mass``
    defaults to ``density`` × the enclosed volume (the convex hull's if the mesh is not closed).
    The collision approximation is the mesh's convex hull. ``friction``: (static, dynamic)
    for PhysX (None: the world's default).

    Raises:
        ValueError: unknown label format, label count ≠ face count, faces missing or listed
            twice, indices out of range, or a mesh file without faces.
    """
    mesh_path, part_label_path = Path(mesh_path), Path(part_label_path)
    mesh = trimesh.load(mesh_path, force="mesh", process=False)
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{mesh_path}: no triangle mesh found")
    mesh.merge_vertices()  # joins duplicated corners (STL); keeps faces and their order
    n_faces = len(mesh.faces)
    names, labels = _read_part_labels(part_label_path, n_faces, part_names)
    hull = mesh.convex_hull
    if mass is None:
        vol = mesh.volume if mesh.is_watertight and mesh.volume > 0 else hull.volume
        mass = density * float(vol)
    return ObjectModel(
        name=name or mesh_path.stem, mesh=mesh, part_names=names, face_part=labels, mass=mass,
        collision=(hull,), description=f"loaded from {mesh_path.name}", friction=friction,
    )


def _read_part_labels(path: Path, n_faces: int, part_names: Sequence[str] | None
                      ) -> tuple[tuple[str, ...], np.ndarray]:
    suffix = path.suffix.lower()
    if suffix == ".json":
        with open(path) as f:
            data = json.load(f)
        if not isinstance(data, dict) or not data:
            raise ValueError(f"{path}: expected a JSON object {{part name: [face indices]}}")
        names = tuple(str(k) for k in data)
        labels = np.full(n_faces, -1, dtype=np.int64)
        for i, (part, faces) in enumerate(data.items()):
            idx = np.asarray(faces)
            if idx.ndim != 1 or (idx.size and not np.issubdtype(idx.dtype, np.integer)):
                raise ValueError(f"{path}: part {part!r} must list integer face indices")
            idx = idx.astype(np.int64)
            bad = idx[(idx < 0) | (idx >= n_faces)]
            if bad.size:
                raise ValueError(
                    f"{path}: part {part!r} lists face {int(bad[0])}, but the mesh has "
                    f"{n_faces} faces (valid: 0..{n_faces - 1})"
                )
            twice = idx[labels[idx] >= 0]
            if twice.size or len(np.unique(idx)) != len(idx):
                f0 = int(twice[0]) if twice.size else int(idx[np.argmax(np.bincount(idx))])
                raise ValueError(f"{path}: face {f0} is listed more than once")
            labels[idx] = i
        missing = np.flatnonzero(labels < 0)
        if missing.size:
            raise ValueError(
                f"{path}: {missing.size} of the mesh's {n_faces} faces have no part "
                f"(first: {missing[:5].tolist()})"
            )
        if part_names is not None and tuple(part_names) != names:
            raise ValueError(f"{path}: part names {names} differ from part_names={part_names}")
        return names, labels
    if suffix == ".npy":
        arr = np.load(path, allow_pickle=False)
        if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(
                f"{path}: expected a 1-D integer array of part indices, got shape "
                f"{arr.shape} and dtype {arr.dtype}"
            )
        if len(arr) != n_faces:
            raise ValueError(f"{path}: {len(arr)} part labels for a mesh with {n_faces} faces")
        if arr.size and arr.min() < 0:
            raise ValueError(f"{path}: part indices must be non-negative")
        n_parts = int(arr.max()) + 1
        names = (tuple(part_names) if part_names is not None
                 else tuple(f"part_{i}" for i in range(n_parts)))
        if len(names) < n_parts:
            raise ValueError(f"{path}: labels go up to {n_parts - 1} but only {len(names)} "
                             f"part names were given")
        return names, arr.astype(np.int64)
    raise ValueError(f"{path}: unsupported part-label format {suffix!r}; use {_LABEL_FORMATS}")


def save_object(model: ObjectModel, mesh_path: str | Path, part_label_path: str | Path) -> None:
    """Write ``model``'s mesh (format from the suffix, e.g. .ply/.obj/.stl) and part labels
    (.json or .npy) so that `load_object` reads them back."""
    part_label_path = Path(part_label_path)
    suffix = part_label_path.suffix.lower()
    if suffix not in (".json", ".npy"):
        raise ValueError(f"{part_label_path}: unsupported part-label format {suffix!r}; "
                         f"use {_LABEL_FORMATS}")
    model.mesh.export(Path(mesh_path))
    if suffix == ".json":
        data = {name: np.flatnonzero(model.face_part == i).tolist()
                for i, name in enumerate(model.part_names)}
        part_label_path.write_text(json.dumps(data))
    else:
        np.save(part_label_path, model.face_part)

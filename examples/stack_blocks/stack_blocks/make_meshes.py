"""Regenerate the example's block meshes and their part-label files (trimesh).

    python examples/stack_blocks/stack_blocks/make_meshes.py   # rewrites stack_blocks/meshes/

Each block is a closed box (12 triangles) in the object-frame convention of the catalogue: z
up, resting on z = 0, its footprint centred on x = y = 0. Every face is labelled by its
outward normal: ``bottom`` (−z), ``top`` (+z) or ``sides``. The mesh is written as PLY and the
labels as JSON ``{part: [face indices]}``, the two files
:func:`skillprior.sim.world.user_meshes.load_object` reads.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh

MESH_DIR = Path(__file__).resolve().parent / "meshes"
BLOCKS = {
    "cube": (0.050, 0.050, 0.050),   # the held block of object sets 0 and 2
    "brick": (0.065, 0.045, 0.040),  # the held block of object set 1
    "slab": (0.085, 0.085, 0.060),   # the block stacked on in object set 0
}
"""name → (x, y, z) extents, metres."""


def block_mesh(extents: tuple[float, float, float]) -> tuple[trimesh.Trimesh, dict[str, list]]:
    """A box of ``extents`` standing on z = 0 and its part labels {part: [face indices]}."""
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation((0.0, 0.0, extents[2] / 2))
    nz = mesh.face_normals[:, 2]
    parts = {"bottom": np.flatnonzero(nz < -0.9), "top": np.flatnonzero(nz > 0.9),
             "sides": np.flatnonzero(np.abs(nz) <= 0.9)}
    return mesh, {name: idx.tolist() for name, idx in parts.items()}


def write_blocks(out: Path = MESH_DIR) -> list[Path]:
    """Write ``<name>.ply`` and ``<name>.json`` for every block of :data:`BLOCKS` to ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, extents in BLOCKS.items():
        mesh, parts = block_mesh(extents)
        mesh.export(out / f"{name}.ply", encoding="ascii")
        (out / f"{name}.json").write_text(json.dumps(parts) + "\n")
        written += [out / f"{name}.ply", out / f"{name}.json"]
    return written


if __name__ == "__main__":
    for path in write_blocks():
        print(path)

"""The exact geometry of the objects in a scene: mesh parts' boxes, placing on the table."""

from __future__ import annotations

import math

import numpy as np

from skillprior.geometry import part_box, pose, rot, transform_points
from skillprior.sim.world.object_model import ObjectModel


class Geometry:
    """Exact part geometry of one object model (mesh vertices per part), for success checks."""

    def __init__(self, model: ObjectModel) -> None:
        self.model = model
        faces = np.asarray(model.mesh.faces)
        verts = np.asarray(model.mesh.vertices, dtype=np.float64)
        self._part_vertices = {
            name: verts[np.unique(faces[model.face_part == i])]
            for i, name in enumerate(model.part_names)
        }
        self.vertices = verts
        self.hull = np.asarray(model.mesh.convex_hull.vertices, dtype=np.float64)

    def part_vertices(self, part: str) -> np.ndarray:
        try:
            return self._part_vertices[part]
        except KeyError:
            raise KeyError(f"{self.model.name} has no part {part!r}; "
                           f"parts: {self.model.part_names}") from None

    def part_box(self, part: str, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centre (3,) and extent (3,) of the part's axis-aligned box in base at pose T."""
        return part_box(transform_points(T, self.part_vertices(part)))

    def bounds(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Low and high corner (3,) of the whole object's box in base at pose T."""
        p = transform_points(T, self.hull)
        return p.min(axis=0), p.max(axis=0)

    def bounds_along(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Low / high corners (N, 3) of the whole object's box for poses T (N, 4, 4)."""
        p = np.einsum("nij,pj->npi", T[:, :3, :3], self.hull) + T[:, None, :3, 3]
        return p.min(axis=1), p.max(axis=1)


def place_pose(model: ObjectModel, x: float, y: float, yaw: float, table_z: float,
               flip: bool = False) -> np.ndarray:
    """(4, 4) pose standing ``model`` on the table at (x, y) rotated by ``yaw``
    (upside down about its own x axis if ``flip``); its lowest point touches the table."""
    R = rot("z", yaw)
    if flip:
        R = R @ rot("x", math.pi)
    lowest = float((np.asarray(model.mesh.vertices) @ R.T)[:, 2].min())
    return pose(R, (x, y, table_z - lowest))


def footprint_radius(model: ObjectModel) -> float:
    """Radius of the object's footprint (half the diagonal of its x-y extent)."""
    return 0.5 * float(np.hypot(*model.extents[:2]))


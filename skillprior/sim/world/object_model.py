"""One object model: a closed triangle mesh with a part label per face, and its queries.

Every mesh is one closed, outward-wound surface in the object frame (metres); its
``collision`` hulls approximate its volume for physics. The catalogue
(:mod:`skillprior.sim.world.objects`) and the user meshes
(:mod:`skillprior.sim.world.user_meshes`) make them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

_ARRAY = np.ndarray



@dataclass(frozen=True, eq=False)
class ObjectModel:
    """One object: a closed triangle mesh in the object frame, with a part label per face.

    Attributes:
        name: catalogue name (or the user's name for a loaded mesh).
        mesh: the surface, outward-wound; treat it as read-only.
        part_names: the part names; part ``i`` is ``part_names[i]``.
        face_part: ``(n_faces,)`` int64, the part index of each face of ``mesh``.
        mass: kilograms.
        collision: convex hulls (object frame) approximating the volume, for physics.
        description: where the object comes from.
        friction: (static, dynamic) friction coefficients PhysX gives the object, or None for
            the world's default (every catalogue object).
    """

    name: str
    mesh: trimesh.Trimesh
    part_names: tuple[str, ...]
    face_part: _ARRAY
    mass: float
    collision: tuple[trimesh.Trimesh, ...] = field(default=())
    description: str = ""
    friction: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        labels = np.array(self.face_part, dtype=np.int64).reshape(-1)
        n_faces = len(self.mesh.faces)
        if labels.shape != (n_faces,):
            raise ValueError(
                f"{self.name}: {labels.size} part labels for a mesh with {n_faces} faces"
            )
        names = tuple(str(p) for p in self.part_names)
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: duplicate part names {names}")
        if n_faces and (labels.min() < 0 or labels.max() >= len(names)):
            raise ValueError(
                f"{self.name}: part labels must lie in [0, {len(names)}), "
                f"got [{labels.min()}, {labels.max()}]"
            )
        empty = [names[i] for i in range(len(names)) if not np.any(labels == i)]
        if empty:
            raise ValueError(f"{self.name}: parts without faces: {empty}")
        if not self.mass > 0:
            raise ValueError(f"{self.name}: mass must be positive, got {self.mass}")
        labels.flags.writeable = False
        object.__setattr__(self, "face_part", labels)
        object.__setattr__(self, "part_names", names)
        object.__setattr__(self, "collision", tuple(self.collision))
        object.__setattr__(self, "mass", float(self.mass))
        if self.friction is not None:
            f = tuple(float(x) for x in self.friction)
            if len(f) != 2 or not all(x >= 0 for x in f):
                raise ValueError(f"{self.name}: friction must be (static, dynamic) >= 0, got "
                                 f"{self.friction!r}")
            object.__setattr__(self, "friction", f)

    # -- sizes ---------------------------------------------------------------------------------

    @property
    def n_parts(self) -> int:
        return len(self.part_names)

    @property
    def bounds(self) -> _ARRAY:
        """(2, 3): min and max corner of the axis-aligned bounding box."""
        return np.asarray(self.mesh.bounds, dtype=np.float64)

    @property
    def extents(self) -> _ARRAY:
        """(3,): bounding-box size along x, y, z."""
        return self.bounds[1] - self.bounds[0]

    @property
    def volume(self) -> float:
        """Volume enclosed by the mesh (m³; the material of a thin-walled container)."""
        return float(self.mesh.volume)

    @property
    def density(self) -> float:
        """kg/m³ such that the collision hulls, filled at this density, weigh ``mass``.

        This is what a physics engine that integrates density over the collision shapes needs.
        """
        vol = sum(float(h.volume) for h in self.collision) or self.volume
        return self.mass / vol

    def part_id(self, name: str) -> int:
        try:
            return self.part_names.index(name)
        except ValueError:
            raise KeyError(f"{self.name} has no part {name!r}; parts: {self.part_names}") from None

    def part_areas(self) -> _ARRAY:
        """(n_parts,): surface area of each part (m²)."""
        return np.bincount(
            self.face_part, weights=self.mesh.area_faces, minlength=self.n_parts
        ).astype(np.float64)

    # -- sampling ------------------------------------------------------------------------------

    def sample_points(self, n: int, rng: np.random.Generator) -> tuple[_ARRAY, _ARRAY, _ARRAY]:
        """Sample ``n`` points uniformly by area on the surface.

        Returns:
            points ``(n, 3)`` float64, outward unit normals ``(n, 3)`` float64 (the face normals)
            and part indices ``(n,)`` int64. The same generator state gives the same samples.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        n = int(n)
        if n < 0:
            raise ValueError(f"n must be non-negative, got {n}")
        areas = np.asarray(self.mesh.area_faces, dtype=np.float64)
        face = rng.choice(len(areas), size=n, p=areas / areas.sum())
        u, v = rng.random((2, n))
        flip = u + v > 1.0
        u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
        tri = np.asarray(self.mesh.triangles, dtype=np.float64)[face]
        points = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (
            tri[:, 2] - tri[:, 0]
        )
        normals = np.asarray(self.mesh.face_normals, dtype=np.float64)[face]
        return points, normals, self.face_part[face].copy()

    def contains(self, points: _ARRAY) -> _ARRAY:
        """(m,) bool: whether each point lies inside the (closed) mesh, by winding number."""
        return winding_number(self.mesh, points) > 0.5


def winding_number(mesh: trimesh.Trimesh, points: _ARRAY, chunk: int = 256) -> _ARRAY:
    """Generalised winding number of ``points`` (m, 3) w.r.t. ``mesh``: ~1 inside, ~0 outside.

    Exact for closed, outward-wound meshes and needs no ray-casting backend.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    out = np.empty(len(pts))
    for s in range(0, len(pts), chunk):
        d = tri[None] - pts[s : s + chunk, None, None, :]  # (c, F, 3, 3)
        a, b, c = d[..., 0, :], d[..., 1, :], d[..., 2, :]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = np.einsum("...i,...i", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("...i,...i", a, b) * lc
            + np.einsum("...i,...i", b, c) * la
            + np.einsum("...i,...i", c, a) * lb
        )
        out[s : s + chunk] = np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)
    return out

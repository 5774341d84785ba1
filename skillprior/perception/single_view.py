"""An object's model from one view: its segmented points completed by extrusion to the table.

Kroemer & Sukhatme: "Coarse 3D models of the objects were computed from a single view point by
extruding their shapes." :func:`extrude` takes an object's segmented cloud from one picture, the
camera's position and the table's plane, and fills the space behind what was seen down to the
table:

* every seen point p (downsampled to ``voxel``) is swept along a direction u until it meets the
  table plane, at its *foot* f = p + s u;
* the **footprint** is the set of table cells (``voxel`` squares in the plane) hit by a foot,
  closed by one cell and with its holes filled (dropped pixels); its cells give the model's
  **bottom** (on the plane, normal −n);
* the footprint's **outline** cells give the **sides**: a column of points from the cell back
  along −u up to the highest point seen above that cell (over the cell and its 8 neighbours),
  with the outline's outward normal (the negative gradient of the smoothed footprint), made
  perpendicular to u;
* the **seen surface** keeps its points, with PCA normals (k nearest neighbours) turned towards
  the camera. A side or bottom point within ¾ voxel of a seen point whose normal does not
  oppose its own (cosine ≥ −0.5) is dropped: what is seen wins. One whose nearby seen points
  all face the other way (cosine < −0.5) is another face of the solid and stays: an object
  thinner than ¾ voxel (a 2 mm knife blade, 5 mm voxels) keeps its bottom under its seen top
  and its hidden side behind its seen one, as an extruded solid has both faces (dropping by
  distance alone left it a one-sided sheet). −0.5 is the "opposing normals" threshold of the
  parts' interaction test and of grabcut.potts_edges, not fitted here. Measured (seed 0, the
  six tasks regenerated, against the same files made by distance alone): the points it adds lie
  on the object (knife 523, +7 %: median 2.7 mm from the fused 4-view model, 76 % with its
  normal within 60°; cup/mug 1773, 84 %); the knife blade's mean normal along its y went from
  ±0.4 to ±0.2. Part IoU (evaluate CLI) cut 0.283 → 0.281 (blade 0.323 both: up in the demos
  seen from the other side, 2/9/11, down in 0/1/3/5/8), push 0.540 → 0.512 (screwdriver tip
  0.176 → 0.125), pour 0.167 → 0.192, place 0.763 → 0.759, tilt 0.933 → 0.932, wipe 0.912.

The sweep direction (``direction``): ``"down"`` (default), along the table's normal — the
object is taken to fill the space under what was seen, a 2.5D height map; an upright box seen
from above and in front gives its own footprint. ``"view"``, along each camera ray — the
object is taken to fill its whole shadow, the conservative model consistent with the picture;
its footprint is the box's plus the top face's shadow cast from the camera, h · cot(elevation)
deeper (about 10 cm for an 8 cm box seen at 40°). The paper does not say which direction; the
default is the one whose footprint is the object's own.

API
---
* ``extrude(points, camera_origin, plane, config=None) -> SingleViewModel``: ``points`` (P, 3),
  ``camera_origin`` (3,), ``plane`` (4,) (unit normal n pointing up, offset d: height
  ``n · p + d``), all in one frame (``base_link``).
* ``SingleViewModel``: ``points`` (Q, 3), ``normals`` (Q, 3) unit, ``kind`` (Q,) int8 (0 seen,
  1 side, 2 bottom), ``footprint_area`` (m²: the footprint's cells, its outline cells counted
  half, as a boundary cell is on average half covered), ``footprint`` (F, 3) the footprint
  cells' centres on the plane; ``in_frame(T_frame_base)`` maps points and normals to another frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from skillprior.point_clouds import estimate_normals, voxel_downsample

__all__ = ["DIRECTIONS", "ExtrusionConfig", "SingleViewModel", "extrude"]

DIRECTIONS = ("down", "view")
SEEN, SIDE, BOTTOM = 0, 1, 2
OPPOSING = -0.5  # cosine under which two normals oppose: parts.py's and grabcut.potts_edges'


@dataclass(frozen=True)
class ExtrusionConfig:
    """``direction``: "down" or "view" (module docstring); ``voxel``: spacing of the model's
    points and size of the footprint's cells (m; the fused models' 5 mm); ``k``: neighbours of
    the seen surface's PCA normals; ``min_points``: fewer seen points is no model."""

    direction: str = "down"
    voxel: float = 0.005
    k: int = 16
    min_points: int = 10

    def __post_init__(self) -> None:
        if self.direction not in DIRECTIONS:
            raise ValueError(f"ExtrusionConfig.direction must be one of {DIRECTIONS}, got "
                             f"{self.direction!r}")
        if not self.voxel > 0:
            raise ValueError(f"ExtrusionConfig.voxel must be > 0, got {self.voxel!r}")
        if self.k < 3 or self.min_points < 3:
            raise ValueError("ExtrusionConfig: k and min_points must be >= 3")


@dataclass(frozen=True)
class SingleViewModel:
    """An extruded single-view model (see the module docstring for the fields)."""

    points: np.ndarray
    normals: np.ndarray
    kind: np.ndarray
    footprint: np.ndarray
    footprint_area: float

    def __len__(self) -> int:
        return len(self.points)

    def in_frame(self, T_frame_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(points, normals) mapped by the 4×4 pose ``T_frame_base`` (e.g. the inverse of an
        object's pose: the model in the object's frame)."""
        T = np.asarray(T_frame_base, dtype=np.float64)
        return self.points @ T[:3, :3].T + T[:3, 3], self.normals @ T[:3, :3].T


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(normal, e1)])


def _duplicates_seen(points: np.ndarray, normals: np.ndarray, seen_tree: cKDTree,
                     seen_normals: np.ndarray, radius: float) -> np.ndarray:
    """(N,) bool: extruded ``points`` (N, 3) with ``normals`` (N, 3) that a seen point (in
    ``seen_tree``, normals (S, 3)) within ``radius`` duplicates: one whose normal does not
    oppose the point's (cosine ≥ ``OPPOSING``)."""
    pairs = cKDTree(points).sparse_distance_matrix(seen_tree, radius, output_type="ndarray")
    i, j = pairs["i"], pairs["j"]
    facing = np.einsum("ij,ij->i", normals[i], seen_normals[j]) >= OPPOSING
    out = np.zeros(len(points), dtype=bool)
    out[i[facing]] = True
    return out


def extrude(points: np.ndarray, camera_origin: np.ndarray, plane: np.ndarray,
            config: ExtrusionConfig | None = None) -> SingleViewModel:
    """The single-view model of one object's seen points (see the module docstring)."""
    cfg = config or ExtrusionConfig()
    points = np.asarray(points, dtype=np.float64)
    camera = np.asarray(camera_origin, dtype=np.float64).reshape(-1)
    plane = np.asarray(plane, dtype=np.float64).reshape(-1)
    if points.ndim != 2 or points.shape[1] != 3 or not np.all(np.isfinite(points)):
        raise ValueError(f"points must be finite with shape (P, 3), got {points.shape}")
    if camera.shape != (3,) or plane.shape != (4,):
        raise ValueError(f"camera_origin must be (3,) and plane (4,), got {camera.shape} and "
                         f"{plane.shape}")
    n = plane[:3]
    if abs(np.linalg.norm(n) - 1.0) > 1e-6:
        raise ValueError(f"plane's normal must be a unit vector, got norm {np.linalg.norm(n)}")
    d = plane[3]
    if camera @ n + d <= 0:
        raise ValueError("the camera must be above the plane (its normal points up, towards "
                         "the camera)")
    seen, _ = voxel_downsample(points, cfg.voxel)
    height = seen @ n + d
    seen = seen[height > 0]  # points on or under the table are the table's
    if len(seen) < cfg.min_points:
        raise ValueError(f"extrude: {len(seen)} points above the table, need at least "
                         f"{cfg.min_points}")
    seen_normals = estimate_normals(seen, k=cfg.k, viewpoint=camera)
    height = seen @ n + d

    if cfg.direction == "down":
        u = np.broadcast_to(-n, seen.shape)
    else:
        u = seen - camera
        u = u / np.linalg.norm(u, axis=1, keepdims=True)
    down = -(u @ n)  # > 0: the sweep reaches the table
    reach = down > 1e-6
    seen_sw, u_sw, length = seen[reach], u[reach], height[reach] / down[reach]
    feet = seen_sw + length[:, None] * u_sw

    basis = _plane_basis(n)
    origin = -d * n  # the plane's point nearest the frame's origin
    uv = (feet - origin) @ basis.T
    cell = np.floor(uv / cfg.voxel).astype(np.int64)
    lo = cell.min(axis=0) - 2
    idx = cell - lo
    shape = tuple(idx.max(axis=0) + 3)
    hit = np.zeros(shape, dtype=bool)
    hit[idx[:, 0], idx[:, 1]] = True
    top = np.zeros(shape)
    np.maximum.at(top, (idx[:, 0], idx[:, 1]), length)

    ring = np.ones((3, 3), bool)
    footprint = ndimage.binary_fill_holes(ndimage.binary_closing(hit, structure=ring)) | hit
    cross = ndimage.generate_binary_structure(2, 1)
    outline = footprint & ~ndimage.binary_erosion(footprint, structure=cross, border_value=0)
    top = ndimage.maximum_filter(top, size=3)

    def lift(ij: np.ndarray) -> np.ndarray:
        """(N, 3) centres of cells (N, 2) on the plane."""
        return origin + ((ij + lo + 0.5) * cfg.voxel) @ basis

    bottom_cells = np.argwhere(footprint)
    bottom = lift(bottom_cells)
    bottom_normals = np.broadcast_to(-n, bottom.shape).copy()

    smooth = ndimage.gaussian_filter(footprint.astype(np.float64), sigma=1.0)
    gi, gj = np.gradient(smooth)
    side_cells = np.argwhere(outline)
    feet_side = lift(side_cells)
    m = -(gi[outline][:, None] * basis[0] + gj[outline][:, None] * basis[1])
    if cfg.direction == "down":
        u_side = np.broadcast_to(-n, feet_side.shape)
    else:
        u_side = feet_side - camera
        u_side = u_side / np.linalg.norm(u_side, axis=1, keepdims=True)
    m = m - np.einsum("ij,ij->i", m, u_side)[:, None] * u_side
    norm = np.linalg.norm(m, axis=1)
    good = norm > 1e-9
    side_p, side_n = [], []
    heights = top[outline]
    for q, uq, mq, tq in zip(feet_side[good], u_side[good], m[good] / norm[good, None],
                             heights[good], strict=True):
        t = np.arange(1, int(tq / cfg.voxel) + 1) * cfg.voxel
        side_p.append(q - t[:, None] * uq)
        side_n.append(np.broadcast_to(mq, (len(t), 3)))
    side = np.concatenate(side_p) if side_p else np.zeros((0, 3))
    side_normals = np.concatenate(side_n) if side_n else np.zeros((0, 3))

    tree = cKDTree(seen)
    parts_p, parts_n, parts_k = [seen], [seen_normals], [np.full(len(seen), SEEN, np.int8)]
    for p, nn, kind in ((side, side_normals, SIDE), (bottom, bottom_normals, BOTTOM)):
        if len(p):
            keep = ~_duplicates_seen(p, nn, tree, seen_normals, 0.75 * cfg.voxel)
            parts_p.append(p[keep])
            parts_n.append(nn[keep])
            parts_k.append(np.full(int(keep.sum()), kind, np.int8))
    normals = np.concatenate(parts_n)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return SingleViewModel(points=np.concatenate(parts_p), normals=normals,
                           kind=np.concatenate(parts_k), footprint=bottom,
                           footprint_area=float((footprint.sum() - 0.5 * outline.sum())
                                                * cfg.voxel**2))

"""Local geometric features of a point cloud and its k-nearest-neighbour graph.

Kroemer & Sukhatme (Sec. III-A) describe every point of an object's 3D model by "the position, the
normal, the curvature, and spectral features [...] based on its local neighbourhood" (citing
Munoz et al., ICRA 2009) and connect the points by a k-nearest-neighbour graph; both feed the 3D
GrabCut of `skillprior.perception.grabcut`.

API
---
* ``point_features(points, normals=None, k=16) -> PointFeatures``: per point, from its ``k``
  nearest neighbours (itself included), the covariance's eigenvalues and the features below.
* ``knn_graph(points, k=8) -> edges (E, 2) int64``: the symmetric kNN graph, each undirected edge
  once with ``i < j``.
* ``PointFeatures.matrix(blocks)`` stacks chosen feature blocks into a (P, D) float64 array.
* ``edge_normals(points, radius=0.015, max_thickness=0.002, min_shift=0.3) -> (P, 3)``: the
  outward edge direction of points on the rim of a thin sheet or the end of a thin rod (zero
  rows elsewhere); see "Edges of thin structures" below.

Features (P points; eigenvalues of the neighbourhood covariance e1 >= e2 >= e3 >= 0)
-----------------------------------------------------------------------------------
* ``positions`` (P, 3): the points themselves (object frame, metres).
* ``normals`` (P, 3): unit eigenvector of e3 (PCA normal). Its sign is chosen to agree with the
  given normals where they are given (``n_pca . n_given >= 0``), else to point away from the
  cloud's centroid.
* ``input_normals`` (P, 3) or None: the given normals, normalised to unit length (feature block
  ``input_normal``). On a model's cloud they are exact where the PCA normals blur across edges
  (the PCA normal of a point within a neighbourhood radius of a box's edge tilts towards the
  other face); `skillprior.perception.grabcut` prefers them when present.
* ``curvature`` (P,): change of curvature e3 / (e1 + e2 + e3) (Pauly et al.; 0 on a plane, 1/3 for
  isotropic scatter). This is the brief's "lambda0 / sum(lambda)" with lambda0 the smallest.
* ``eigenvalues`` (P, 3): (e1, e2, e3) / (e1 + e2 + e3), descending, summing to 1.
* Spectral features: Munoz et al. 2009's linear-ness, surface-ness and scatter-ness in the
  normalised "dimensionality" form of Demantke et al. 2011, on the standard deviations
  s_i = sqrt(e_i) along the principal axes, so that each lies in [0, 1] and the three sum to 1:
  ``linearity`` (s1 - s2) / s1, ``planarity`` (s2 - s3) / s1, ``scattering`` s3 / s1; and
  ``anisotropy`` (s1 - s3) / s1, ``omnivariance`` (e1 e2 e3)^(1/3) / (e1 + e2 + e3),
  ``eigenentropy`` -sum(ei log ei) of the normalised eigenvalues. (On the variances instead, as in
  Weinmann et al. 2015, 16-neighbour patches of randomly sampled planes came out more linear than
  planar for 41 % of the points; on the standard deviations the shape reads as planar.)

A plane gives planarity ~1, curvature ~0; a line linearity ~1; isotropic scatter scattering ~1.
Degenerate neighbourhoods (all neighbours on one point, e1 = 0) get linearity = planarity = 0,
scattering = 1 and curvature = 1/3 rather than NaN.

Edges of thin structures (`edge_normals`)
-----------------------------------------
A cloud fused from depth views at a voxel size (5 mm here) represents a part thinner than about
a voxel as a single sheet (a knife's blade, a bowl's 4 mm rim) or a single line (a
screwdriver's shaft and tip), whose PCA normals are the sheet's normal or an arbitrary direction
across the line. The faces that close such a part at its boundary (the blade's cutting edge, the
rim's top, the tip's end) are narrower than a voxel and carry no points, although they are the
faces that touch other objects. The paper's models were "computed from a single view point by
extruding their shapes", which gives a thin shape exactly those faces: the extruded outline, with
normals that point outwards in the plane of the shape. `edge_normals` recovers them from the
cloud: a point lies on such an edge when its neighbourhood within ``radius`` is thin (standard
deviation along its thinnest principal axis at most ``max_thickness``) and the point lies off the
neighbourhood's centroid, within the structure's own span (the principal axes that are not thin:
two for a sheet, the first one for a rod, whose second axis is thin as well), by more than
``min_shift * radius`` (0 inside a uniformly sampled patch, 4 / (3 pi) = 0.42 of the radius on a
straight boundary, 0.5 at a line's end), and nothing of the cloud lies beyond it: no point within
two radii lies within 60 degrees of that offset's direction, farther than 0.4 radii (6 mm, about a
voxel: the edge's own layer of points). Its edge normal is that offset's direction. A closed
surface has no such points: its edges join two faces, whose union is not thin. The emptiness test
matters on sparse samples: on 1500 random samples of a 20 x 12 x 8 cm box (about 10 points per
neighbourhood) the centroid's noise alone marked 122 points inside its faces; with the test, 0 to
9 points of such random boxes (400 to 1500 points) are marked, and none of 5 mm voxel clouds of
boxes either way. Measured on the
generated clouds (5 mm voxels), the defaults mark the knife's cutting edge (normals -z within a
few degrees), spine and tip, a bowl's and a cup's rim (+z), a screwdriver's tip end (+x, 4 to 6
points) and a spatula's outline, and no point of the boxes, cans, blocks, sponges, bananas or
bottles.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["FEATURE_BLOCKS", "MIN_POINTS", "PointFeatures", "edge_normals", "knn_graph",
           "point_features"]

MIN_POINTS = 4
"""The fewest points a cloud may have: a 3-D covariance needs at least 4 points to be full."""

_EPS = 1e-12

FEATURE_BLOCKS = {
    "position": 3, "normal": 3, "input_normal": 3, "curvature": 1, "linearity": 1, "planarity": 1,
    "scattering": 1, "omnivariance": 1, "anisotropy": 1, "eigenentropy": 1,
}
"""Feature block names accepted by `PointFeatures.matrix` and their widths."""


@dataclass(frozen=True)
class PointFeatures:
    """Per-point local geometry of a cloud of P points (see the module docstring)."""

    positions: np.ndarray  # (P, 3)
    normals: np.ndarray  # (P, 3) unit
    eigenvalues: np.ndarray  # (P, 3) normalised, descending
    curvature: np.ndarray  # (P,)
    linearity: np.ndarray  # (P,)
    planarity: np.ndarray  # (P,)
    scattering: np.ndarray  # (P,)
    omnivariance: np.ndarray  # (P,)
    anisotropy: np.ndarray  # (P,)
    eigenentropy: np.ndarray  # (P,)
    k: int  # neighbourhood size actually used
    input_normals: np.ndarray | None = None  # (P, 3) unit, the given normals

    @property
    def n_points(self) -> int:
        return int(self.positions.shape[0])

    def matrix(self, blocks: Sequence[str] = ("position", "normal", "curvature", "linearity",
                                              "planarity", "scattering")) -> np.ndarray:
        """Stack the named feature blocks into a (P, D) float64 array (D = sum of widths)."""
        cols = []
        for b in blocks:
            if b not in FEATURE_BLOCKS:
                raise ValueError(f"unknown feature block {b!r}; choose from {list(FEATURE_BLOCKS)}")
            attr = {"position": "positions", "normal": "normals",
                    "input_normal": "input_normals"}.get(b, b)
            arr = getattr(self, attr)
            if arr is None:
                raise ValueError(f"feature block {b!r} is not available (no normals were given)")
            cols.append(arr.reshape(self.n_points, -1))
        return np.concatenate(cols, axis=1).astype(np.float64)


def _check_cloud(points: np.ndarray, name: str = "points") -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"{name} must have shape (P, 3), got {pts.shape}")
    if pts.shape[0] < MIN_POINTS:
        raise ValueError(f"{name}: a cloud needs at least {MIN_POINTS} points, got {pts.shape[0]}")
    if not np.all(np.isfinite(pts)):
        bad = int(np.sum(~np.all(np.isfinite(pts), axis=1)))
        raise ValueError(f"{name}: {bad} of {pts.shape[0]} rows are not finite (NaN or inf)")
    return pts


def point_features(points: np.ndarray, normals: np.ndarray | None = None,
                   k: int = 16) -> PointFeatures:
    """Local geometric features of each point from its ``k`` nearest neighbours.

    points (P, 3), normals (P, 3) or None (only their signs are used, to orient the PCA normals).
    ``k`` counts the point itself and is clipped to P. Raises ValueError on fewer than
    `MIN_POINTS` points or non-finite values.
    """
    pts = _check_cloud(points)
    n = pts.shape[0]
    if k < MIN_POINTS:
        raise ValueError(f"k must be at least {MIN_POINTS}, got {k}")
    k = min(int(k), n)
    tree = cKDTree(pts)
    _, idx = tree.query(pts, k=k)  # (P, k), the point itself among them
    nb = pts[idx]  # (P, k, 3)
    centred = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("pki,pkj->pij", centred, centred) / k  # (P, 3, 3)
    evals, evecs = np.linalg.eigh(cov)  # ascending
    evals = np.clip(evals, 0.0, None)
    lam = evals[:, ::-1]  # descending e1 >= e2 >= e3
    total = lam.sum(axis=1)
    degenerate = total <= _EPS
    safe_total = np.where(degenerate, 1.0, total)
    norm = np.where(degenerate[:, None], 1.0 / 3.0, lam / safe_total[:, None])
    e1, e2, e3 = norm[:, 0], norm[:, 1], norm[:, 2]
    s1, s2, s3 = np.sqrt(e1), np.sqrt(e2), np.sqrt(e3)
    safe_s1 = np.maximum(s1, _EPS)
    linearity = (s1 - s2) / safe_s1
    planarity = (s2 - s3) / safe_s1
    scattering = s3 / safe_s1
    anisotropy = (s1 - s3) / safe_s1
    omnivariance = np.cbrt(e1 * e2 * e3)
    with np.errstate(divide="ignore", invalid="ignore"):
        ent_terms = np.where(norm > _EPS, norm * np.log(np.maximum(norm, _EPS)), 0.0)
    eigenentropy = -ent_terms.sum(axis=1)
    curvature = e3.copy()

    nrm = evecs[:, :, 0]  # eigenvector of the smallest eigenvalue, (P, 3)
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), _EPS)
    if normals is not None:
        ref = np.asarray(normals, dtype=np.float64)
        if ref.shape != pts.shape:
            raise ValueError(f"normals must have shape {pts.shape}, got {ref.shape}")
        if not np.all(np.isfinite(ref)):
            raise ValueError("normals contain non-finite values")
        length = np.linalg.norm(ref, axis=1)
        if np.any(length <= _EPS):
            raise ValueError(f"{int(np.sum(length <= _EPS))} given normals have zero length")
        ref = ref / length[:, None]
    else:
        ref = pts - pts.mean(axis=0)
    sign = np.where(np.einsum("pi,pi->p", nrm, ref) < 0.0, -1.0, 1.0)
    nrm = nrm * sign[:, None]

    return PointFeatures(positions=pts, normals=nrm, eigenvalues=norm, curvature=curvature,
                         linearity=linearity, planarity=planarity, scattering=scattering,
                         omnivariance=omnivariance, anisotropy=anisotropy,
                         eigenentropy=eigenentropy, k=k,
                         input_normals=None if normals is None else ref)


def knn_graph(points: np.ndarray, k: int = 8) -> np.ndarray:
    """Symmetric k-nearest-neighbour graph: (E, 2) int64 edges with i < j, each edge once.

    An edge joins i and j when j is among i's ``k`` nearest other points or i among j's.
    Coincident points are joined too (never an edge from a point to itself).
    """
    pts = _check_cloud(points)
    n = pts.shape[0]
    if k < 1:
        raise ValueError(f"k must be positive, got {k}")
    kk = min(int(k) + 1, n)
    _, idx = cKDTree(pts).query(pts, k=kk)
    i = np.repeat(np.arange(n), kk)
    j = idx.reshape(-1)
    keep = i != j
    i, j = i[keep], j[keep]
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    code = np.unique(lo.astype(np.int64) * n + hi)  # the rows (lo, hi) in lexicographic order
    return np.stack([code // n, code % n], axis=1).astype(np.int64)


def edge_normals(points: np.ndarray, radius: float = 0.015, max_thickness: float = 0.002,
                 min_shift: float = 0.3) -> np.ndarray:
    """(P, 3) unit outward edge directions of the points on the boundary of a thin structure.

    Rows of the other points are zero (see "Edges of thin structures" in the module docstring).
    points (P, 3), in any frame (the result is in the same frame); ``radius`` (m) the
    neighbourhood, ``max_thickness`` (m) the largest standard deviation across a structure that
    counts as thin, ``min_shift`` the centroid offset, as a share of ``radius``, that marks an
    edge. Neighbourhoods of fewer than `MIN_POINTS` points give no edge.
    """
    pts = _check_cloud(points)
    if not (radius > 0 and max_thickness > 0 and min_shift > 0):
        raise ValueError("radius, max_thickness and min_shift must be positive")
    n = pts.shape[0]
    tree = cKDTree(pts)
    idx, mask, sizes = _padded(tree.query_ball_point(pts, radius), n)
    out = np.zeros((n, 3))
    centroid, evals, evecs = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
    # in blocks of points: the (block, k, 3) temporaries stay small (row by row the same numbers)
    for a in range(0, n, _BLOCK):
        b = min(n, a + _BLOCK)
        m = mask[a:b]
        w = m / np.maximum(sizes[a:b], 1)[:, None]  # (B, k) uniform weights over the neighbours
        nb = pts[idx[a:b]]  # (B, k, 3)
        centroid[a:b] = np.einsum("pk,pki->pi", w, nb)
        d = nb - centroid[a:b, None]
        d[~m] *= 0.0  # the padding (as a product, like the rows it replaced: signed zeros)
        evals[a:b], evecs[a:b] = np.linalg.eigh(np.einsum("pk,pki,pkj->pij", w, d, d))
    sd = np.sqrt(np.clip(evals, 0.0, None))
    ok = (sizes >= MIN_POINTS) & (sd[:, 0] <= max_thickness)
    rod = sd[:, 1] <= max_thickness  # a line: only its first axis spans the structure
    offset = pts - centroid
    along1 = np.einsum("pi,pi->p", offset, evecs[:, :, 2])[:, None] * evecs[:, :, 2]
    along2 = np.einsum("pi,pi->p", offset, evecs[:, :, 1])[:, None] * evecs[:, :, 1]
    inside = np.where(rod[:, None], along1, along1 + along2)
    length = np.linalg.norm(inside, axis=1)
    cand = np.nonzero(ok & (length > min_shift * radius))[0]
    if cand.size == 0:
        return out
    u = inside[cand] / length[cand][:, None]  # (C, 3)
    # nothing of the cloud lies beyond an edge: no point of the wider ball within 60 deg of u,
    # farther than the sampling's own jitter (this rejects the centroid noise of sparse samples
    # inside a face); all candidates' balls in one search, tested pair by pair
    balls = tree.query_ball_point(pts[cand], _EDGE_OUTER * radius)
    counts = np.fromiter((len(b) for b in balls), np.int64, cand.size)
    owner = np.repeat(np.arange(cand.size), counts)
    far = pts[np.fromiter(itertools.chain.from_iterable(balls), np.int64, int(counts.sum()))] \
        - pts[cand][owner]
    dist = np.linalg.norm(far, axis=1)
    beyond = (dist > _EDGE_JITTER * radius) \
        & (np.einsum("ni,ni->n", far, u[owner]) > _EDGE_COS * dist)
    blocked = np.bincount(owner[beyond], minlength=cand.size) > 0
    out[cand[~blocked]] = u[~blocked]
    return out


def _padded(lists, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The neighbour lists of ``query_ball_point`` (n lists) as a padded index array (n, k)
    int64 (padding 0), its validity mask (n, k) bool and the lists' sizes (n,)."""
    sizes = np.fromiter((len(nb) for nb in lists), np.int64, n)
    kmax = int(sizes.max()) if n else 0
    mask = np.arange(kmax)[None, :] < sizes[:, None]
    idx = np.zeros((n, kmax), np.int64)
    idx[mask] = np.fromiter(itertools.chain.from_iterable(lists), np.int64, int(sizes.sum()))
    return idx, mask, sizes


_BLOCK = 512  # points per block of edge_normals' neighbourhood covariances
_EDGE_OUTER = 2.0  # the ball that must be empty beyond an edge, in radii
_EDGE_COS = 0.5  # its cone about the edge direction: 60 degrees
_EDGE_JITTER = 0.4  # points nearer than this (in radii, 6 mm: a voxel) are the edge's own layer

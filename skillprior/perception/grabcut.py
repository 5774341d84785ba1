"""3D GrabCut on a point cloud: GMM unaries over local geometry, Potts pairwise terms, min-cut.

Kroemer & Sukhatme (Sec. III-A, V-A) segment an affordance-bearing part from the rest of an
object with GrabCut (Rother et al. 2004) on the object's point cloud: unary potentials from
Gaussian mixture models (three components) over the points' local geometric features, one mixture
for the foreground (the part) and one for the background, Potts pairwise potentials with a
coefficient of one on a k-nearest-neighbour graph, and a minimum cut; the mixtures are re-fitted to
the new segmentation and the cut repeated. The segmentation is initialised with the points that
interact with another object (the seed).

API
---
* ``grabcut_features(pf, blocks=None, resolution=None) -> X (P, D)``: the GMM feature matrix from
  `skillprior.perception.local_features.PointFeatures`, each block divided by its resolution. The
  default blocks are the paper's: position, normal, curvature, linearity, planarity, scattering,
  with the given (model) normals in place of the PCA ones when the cloud came with normals.
* ``grabcut(X, edges, seed, ...) -> GrabCutResult``: the iterated segmentation; ``seed`` (P,) bool.
* ``min_cut(unary, edges, weight) -> labels (P,) bool``: the exact minimiser of the binary energy
  ``sum_i unary[i, l_i] + sum_(i,j) weight_ij [l_i != l_j]`` (PyMaxflow, Boykov-Kolmogorov).
* ``energy(labels, unary, edges, weight) -> float``: that energy.
* ``potts_edges(edges, normals, min_dot=-0.5) -> edges (E', 2)``: the graph without the edges
  between points whose normals oppose (``n_i . n_j < min_dot``), see "Thin walls" below.
* ``UnaryCache(X)``: the unaries of one cloud's segmentations, shared by the runs from
  different seeds on that cloud (``grabcut(..., cache=)``; the results are the same without;
  ``refit="kmeans"`` only: the warm re-fit's unaries depend on the run's history).

Re-fitting the mixtures (``refit``; default ``"kmeans"``)
--------------------------------------------------------
* ``"warm"``: Rother, Kolmogorov & Blake's GrabCut (2004, Fig. 3) as published: each
  side's mixture is initialised once from k-means on the seed segmentation (each cluster's
  weight, mean and covariance: `skillprior.perception.mixture.fit_gmm` with ``max_iter=0``),
  and before every cut each point is assigned to the most likely component of its current
  label's mixture and the components re-estimated from that assignment (one hard-EM step,
  `skillprior.perception.mixture.hard_em_step`), then the min-cut. Components lighter than
  ``min_weight`` are dropped (as below), so a side never gains components.
* ``"kmeans"``: before every cut both mixtures are fitted afresh to the current segmentation
  by `skillprior.perception.mixture.fit_gmm`, scikit-learn's ``GaussianMixture`` algorithm
  (k-means initialisation, EM, ``tol`` 1e-3) in plain NumPy; the unaries are memoised per
  segmentation (`UnaryCache`). The default, for now (below).

The warm re-fit was to become the default as the algorithm the paper cites (a rule fixed before
measuring). It is not, because with it `tests/test_perception_metrics.py`'s thin-wall check
fails: seeded on the bowl's rim, the cut graph's part takes 60 of the 1306 outer-wall points
(the check allows 1 %; the k-means re-fit takes at most 2), so "Thin walls" below holds for the
k-means re-fit only. Left for whoever decides the default. Measured on six task files in the
format of 2026-12 (15 demos each, 5 per object set; 594 GrabCut estimates;
``scripts/bench_parts.py --refit kmeans,warm``, shared 2-core machine, load 4.6-6.4, one BLAS
thread), CPU seconds of the extraction and mean part IoU per task,
kmeans / warm: cut 19.9 / 5.5 s, IoU 0.573 / 0.573; place 7.2 / 5.0 s, 0.741 / 0.732; pour
26.3 / 8.6 s, 0.144 / 0.137; push 23.7 / 7.4 s, 0.483 / 0.487; tilt 17.4 / 8.2 s, 0.919 /
0.915; wipe 61.4 / 20.6 s, 0.825 / 0.832; all six 156.0 / 55.4 s (2.8x less CPU), mean IoU
0.614 / 0.613. The parts change little; the kmeans re-fit's IoUs are those of the code before
the option existed (the same figures to every digit). The measurements in the sections below
were made with the ``"kmeans"`` re-fit.

Choices the paper leaves open (documented here, parameters of `grabcut`)
-----------------------------------------------------------------------
* Label 1 (True) is the foreground (the part); ``unary[:, l]`` is the cost ``-log p_l(x)`` of
  label ``l``.
* Seeds are hard by default (``hard_seed=True``): a seed point stays foreground, as the user's
  strokes do in interactive segmentation. Every other point starts as background and is free.
  With ``hard_seed=False`` the seed is only the initial foreground (the cut may drop it).
* Normals: with PCA normals, which blur across a box's edges, a part seeded on a box's top leaked
  down the sides' upper bands (IoU with the top 0.55-0.80 over 5 clouds of 1500 points, seeded
  with the points within 2 cm of one top point); with the model's normals the top was found
  exactly (IoU 1.0 on all 5). Hence the default above.
* Feature scaling: the full-covariance GMMs are affine-invariant except for their covariance
  floor ``reg_covar``. We divide every feature block by a resolution (``DEFAULT_RESOLUTION``:
  2 cm for positions, 0.1 for normals, 0.05 for curvature and spectral features) and use
  ``reg_covar = 1``, i.e. no mixture component is narrower than that resolution in any feature.
  Finer resolutions make the part stick to the seed's position; coarser ones let it spread over
  the whole geometrically similar surface.
* Iteration stops when the labels stop changing (``converged=True``) or after ``max_iter`` cuts,
  or when a side becomes empty (a GMM cannot be fitted to no points; flagged ``degenerate``).
* The mixtures use up to ``n_components`` (paper: 3) components: no more than the side has
  distinct points (a seed of one or two points still gives a narrow model), and fewer while a
  component would weigh less than ``min_weight`` (0.1). Without that pruning, two stray seed
  points on a can's side (from a cup handle overhanging the rim) got a foreground component of
  their own that grew, iteration by iteration, over a third of the side (IoU of the can's top
  0.3); with it the top is found (IoU 0.99). Clean seeds did as well or better (can top 0.86-0.91
  before, 1.0 after; box top 1.0 either way; a knife's blade 0.93-0.98, which a threshold of 0.2
  lowered to 0.72 for one seed).
* GMM fits are seeded (``random_state``) and deterministic.

Thin walls (ours)
-----------------
On a wall thinner than the kNN graph's reach (a bowl's or a cup's 4 mm wall in a 5 mm-voxel
cloud) the graph joins the inner and the outer surface, and the Potts term then pulls the far
side of the wall into the part with the near side. The two sides of a wall face opposite ways,
so `potts_edges` drops every edge whose endpoints' normals have an inner product below
``min_dot``. The default, -0.5 (more than 120 degrees apart), is the paper's own threshold for
"opposing" normals in its interaction test, fixed before any measurement: it keeps every edge
of a smooth surface (neighbours a few mm apart on a surface curved at centimetres differ by a
few degrees), every edge across a convex box edge (90 degrees, inner product 0) and across
any fold of more than 60 degrees, and removes the edges through a wall, whose sides' normals
are antiparallel (inner product near -1). Without the edges the two sides are separated by
their unaries alone (the normals are GMM features). `skillprior.perception.parts` applies it
with the model's normals (``PartConfig.potts_normal_dot``; None keeps the full graph).

Measured afterwards (not used to choose it): on the catalogue bowl in 5 mm voxels, seeded on an
arc of its rim and inner lip, the full graph put 481-634 of the 1301 outer-wall points into the
part, the cut graph at most 2; on the pour demonstrations (seed 0, demo 0) the bowl's part took
436 outside and 379 inside points with the full graph, 11 and 713 with the cut one. Clean
sheets with exact, antiparallel normals do not leak either way (their unaries already
separate them). Without the edges that pulled it across, the part spreads further over its own
side (the bowl's inside), so the mean IoU with the pour task's opening region did not change
(0.149 full graph, 0.146 cut; push 0.477 / 0.454, cut 0.588 / 0.589).

Why small parts spread (measured; an option, not the default)
-------------------------------------------------------------
A part whose surface looks like its surroundings (a screwdriver's tip on its shaft, a bottle's
opening on its neck, a banana's cut region along the fruit, a bowl's opening region on its inner
wall) is taken over by the whole similar surface. Traced on push, demo 0 (screwdriver, 623
points; the tip 15; the seed 6 points with standard deviations 2 / 0.6 / 0.9 mm):

1. The position floor. With the 2 cm floor every foreground component is 2 cm wide in every
   direction, wider than the shaft's 3 cm cross-section and ten times the seed: the first cut
   already takes 56 points out to 6.7 cm from the seed (the tip's 15 among them).
2. Re-fitting creeps. With a 5 mm floor (the cloud's voxel) the first cut takes 20 points (the
   tip's 15 among them), but each re-fit widens the foreground along the shaft (its position
   deviation 0.8, 1.4, 2.3, 3.1 cm) and the part grows 20, 36, 62, 84, 85 points, stopping where the
   features change (the handle), as with the 2 cm floor. The fixed point is set by the
   background's components (each 3-6 cm wide over the rest of the object), not by the seed.
3. Sharpness. A model fitted to a few points is narrow in every feature (normals, curvature,
   spectral features at their floors), the background's broad: with equal weights the narrow
   model's density is higher on every point whose features match the seed's within about a
   resolution, whatever the position.

A rule fixed before measuring it (``class_weights=True``): the unary is the negative log joint
density ``-log(n_l / N) - log p_l(x)`` of the labelled two-model mixture, each side weighted by
its current share of the points (the labels' maximum-likelihood weights; with equal weights a
6-point seed counts as much as the other 617 points). Measured afterwards: on a hand-built 20 cm
rod (`tests/test_perception_grabcut.py`) it keeps a seed at the rod's end (the part ends within
6-10 mm of the tip in 3 of 3 clouds; equal weights reach 2.9, 9.7 and 8.1 cm). On the
screwdriver it did not: the seed's model still leads by a median 8.5, 6.4 and 4.6 nats at 0-1,
1-2 and 2-4 cm from the seed, more than the seed's -4.6 nats of share, so the first cut takes
the points within about 3 cm and the re-fits creep on as before (the share's penalty shrinking
as the part grows), to the same 85 points. And it can stop a distinct part from growing out of a
small seed (the box top of `tests/test_perception.py`: in one of its three clouds the 11-point
seed stays alone, IoU 0.03 instead of 1.0; the other two still give 1.0), because at the start
the background, which holds the rest of the top, models the top as well as the seed's model
does. Hence it stays an option and the default keeps the two models equally weighted.

The evaluation CLI per task (seed 0, ``sim=quick``, 6 demos each; mean part IoU, equal / class
weights): place 0.712 / 0.717, push 0.475 / 0.480 (tip 0.143 / 0.144, block side 0.808 / 0.816),
tilt 0.905 / 0.909, cut 0.589 / 0.466 (blade 0.968 / 0.762, banana 0.210 / 0.170), pour 0.160 /
0.108 (bottle opening 0.082 / 0.117, bowl opening 0.237 / 0.099), wipe 0.823 / 0.806. The class
weights pull the bottle's part in to its neck and shrink the bowl's, the blade's and the wiped
surface's towards their seeds. A 5 mm position floor alone (the first step above) left the
screwdriver's estimate at 85 points and let the block's pushed side (demo 0) spread from 355 to
1037 points. What remains: the tip, the opening and the cut region are set apart from their
surroundings by position alone, which these features give GrabCut only through a floor that the
re-fits outgrow.

What the seeds allow (measured on the same files, seed 0, 15 demos per task: the union of an
object's interacting points against its affordance part, before any GrabCut; mean over demos).
Where the seed is most of the part GrabCut keeps it (place 0.76-0.92, tilt 0.88-0.94, wipe
0.62-0.93 seed IoU); the misses start earlier:

======================  ===========  ==========  ==============  ===============  ============
part                    seed points  part points  seed precision  IoU(seed, part)  GrabCut IoU
======================  ===========  ==========  ==============  ===============  ============
push: screwdriver tip   4            11          1.00            0.38             0.14
push: block side        84           392         1.00            0.23             0.82
cut: banana cut region  129          263         0.98            0.50             0.18
pour: bottle opening    30           28          0.26            0.16             0.06
pour: bowl opening      24           683         1.00            0.04             0.23
======================  ===========  ==========  ==============  ===============  ============

Three parts are lost to growth along a surface that only position sets apart: the tip along
the shaft, the banana's cut region along the fruit, and the bottle's opening, whose part takes
the whole neck (107-123 points) and 18-1211 points of the body. The bottle's contact points lie
mostly on its neck (74 %) and come from the demos' last one or two frames only (the last alone
in 11 of 15), so no segmentation grown from them isolates the 28-point opening. The bowl's
opening region is 28 times its contact patch, so it needs the growth that spoils the others;
its part takes the rim and inner lip but also 278-952 points of the inside.

The same on the default inputs (single-view models, tracked poses; seed 0, 15 demos per task,
the files regenerated after the held object's model took every segment of its picture,
`skillprior.perception.head_kinect`), mean over demos of: the affordance part present in the
model at all, IoU of the seed union, of the best single GrabCut estimate, and of the part that
the clustering and matching keep:

======================  =========  ========  =============  ==========
part                    perceived  seed IoU  best estimate  final part
======================  =========  ========  =============  ==========
push: screwdriver tip   0.93       0.42      0.19           0.18
push: block side        1.00       0.25      0.90           0.90
cut: knife blade        0.93       0.21      0.67           0.32
cut: banana cut region  1.00       0.49      0.27           0.24
pour: bottle opening    1.00       0.18      0.08           0.08
pour: bowl opening      1.00       0.04      0.27           0.25
======================  =========  ========  =============  ==========

"Perceived" is below 1 where the table-top segmentation never saw the part: the knife's
blade lying flat on the table in its picture, under the segmentation's 1 cm ``min_height``
(cut demos 10 and 12), and most of the screwdriver's tip in push demos 2-4 and 12. The blade
is the one part where the aggregation, not the growth, loses most: its best estimates (0.8-0.9
in 9 of 15 demos) come from the frames with the largest seeds, and the majority vote of its
cluster, which also holds smaller estimates from later frames (and in demos 13 and 14 the
estimates of the knife's contact with the table), keeps their intersection. Traced
(`skillprior.perception.parts`, after the number-of-clusters score took one rule for every
count, 2026-12-15; the final parts above are from then): the blade's best part per demo
before matching averages 0.41, after matching 0.32. The clustering merges a full-blade
estimate with later, smaller ones because their kernel is high (0.72 between demo 0's
169-point and 83-point estimates, with the 2.5 cm added to each position spread), and in
demos 13 and 14 one cluster wins although the kernel has clear groups (1.0 within, 0.32
across in demo 13): one cluster subtracts no inter-cluster value, so its score, the mean
kernel (0.65), beats every split (0.55-0.57). The matching then drops the blade part in
demos 2, 7, 9 and 11: the prototype's (demo 0) blade part is its small late-frame estimate
(kernel 0.67 with demo 9's small part, 0.63 with its blade part), and the single-view model
shows one face of the 2 mm blade, whose mean normal is -0.4 in the knife's y in 7 demos and
+0.4 in 6 (the face the camera saw), so a blade seen from the other side (demos 2, 7, 11)
has kernel 0.01-0.05 with the prototype's. With the best single estimate of each
demo the task would score (0.67 + 0.27) / 2 = 0.47, under the 0.6 target. The table and
this trace predate the two-faced extrusion (`skillprior.perception.single_view`, the same day):
with it the blade model has both faces (mean normal along y ±0.2, not ±0.4) and the files
regenerated with it score, per task, cut 0.281 (blade 0.323: demos 2, 9, 11 up, 0, 1, 3, 5, 8
down), push 0.512 (tip 0.125), pour 0.192; the other rows were not re-measured. The bowl's
opening region spans both sides of its wall (outer lip, rim, inner lip), which the cut graph
of "Thin walls" keeps apart by design.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import maxflow
import numpy as np
from threadpoolctl import ThreadpoolController

from skillprior.perception.local_features import FEATURE_BLOCKS, PointFeatures
from skillprior.perception.mixture import Mixture, fit_gmm, hard_em_step, logsumexp_rows

__all__ = [
    "DEFAULT_BLOCKS",
    "DEFAULT_RESOLUTION",
    "REFITS",
    "GrabCutResult",
    "UnaryCache",
    "energy",
    "grabcut",
    "grabcut_features",
    "min_cut",
    "potts_edges",
]

log = logging.getLogger(__name__)

DEFAULT_BLOCKS: tuple[str, ...] = ("position", "normal", "curvature", "linearity", "planarity",
                                   "scattering")
"""The paper's per-point features: position, normal, curvature and spectral features."""

DEFAULT_RESOLUTION: Mapping[str, float] = {
    "position": 0.02, "normal": 0.1, "input_normal": 0.1, "curvature": 0.05, "linearity": 0.05,
    "planarity": 0.05, "scattering": 0.05, "omnivariance": 0.05, "anisotropy": 0.05,
    "eigenentropy": 0.05,
}
"""Per-block feature resolution (the GMM covariance floor's standard deviation, see above)."""

REFITS: tuple[str, ...] = ("warm", "kmeans")
"""`grabcut`'s ways of re-fitting the mixtures between cuts (see "Re-fitting the mixtures")."""

_HARD = 1e9  # cost that a hard constraint puts on the forbidden label


@dataclass(frozen=True)
class GrabCutResult:
    """Outcome of `grabcut` on P points."""

    labels: np.ndarray  # (P,) bool, True = foreground (the part)
    seed: np.ndarray  # (P,) bool, the initialisation
    n_iter: int  # number of cuts made
    converged: bool  # the labels stopped changing before max_iter
    degenerate: bool = False  # a side became empty; labels are the last valid ones
    energies: list[float] = field(default_factory=list)  # energy after each cut


def grabcut_features(pf: PointFeatures, blocks: Sequence[str] | None = None,
                     resolution: Mapping[str, float] | None = None) -> np.ndarray:
    """Feature matrix (P, D) for `grabcut`: the chosen blocks, each divided by its resolution.

    ``blocks=None`` gives `DEFAULT_BLOCKS`, with ``input_normal`` for ``normal`` when the cloud
    came with normals.
    """
    if blocks is None:
        blocks = tuple("input_normal" if (b == "normal" and pf.input_normals is not None) else b
                       for b in DEFAULT_BLOCKS)
    res = dict(DEFAULT_RESOLUTION)
    if resolution:
        res.update(resolution)
    X = pf.matrix(blocks)
    scale = np.concatenate([np.full(FEATURE_BLOCKS[b], float(res[b])) for b in blocks])
    if np.any(scale <= 0):
        raise ValueError("feature resolutions must be positive")
    return X / scale


def energy(labels: np.ndarray, unary: np.ndarray, edges: np.ndarray,
           weight: float | np.ndarray = 1.0) -> float:
    """``sum_i unary[i, l_i] + sum_e weight_e [l_i != l_j]`` for boolean labels (P,)."""
    lab = np.asarray(labels, dtype=bool)
    u = np.asarray(unary, dtype=np.float64)
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    w = np.broadcast_to(np.asarray(weight, dtype=np.float64), (e.shape[0],))
    data = float(u[np.arange(lab.size), lab.astype(np.int64)].sum())
    smooth = float(w[lab[e[:, 0]] != lab[e[:, 1]]].sum())
    return data + smooth


def min_cut(unary: np.ndarray, edges: np.ndarray,
            weight: float | np.ndarray = 1.0) -> np.ndarray:
    """Exact minimiser of the binary Potts energy (see `energy`) by a minimum s-t cut.

    unary (P, 2) finite costs, edges (E, 2) int node pairs, weight scalar or (E,) >= 0.
    Returns labels (P,) bool (True = label 1). Source side = label 1: a node left on the source
    side cuts its sink edge (cost ``unary[i, 1]``), one on the sink side its source edge
    (``unary[i, 0]``). Unaries are shifted per node to be non-negative (argmin unchanged).
    """
    u = np.asarray(unary, dtype=np.float64)
    if u.ndim != 2 or u.shape[1] != 2:
        raise ValueError(f"unary must have shape (P, 2), got {u.shape}")
    if not np.all(np.isfinite(u)):
        raise ValueError("unary costs must be finite")
    n = u.shape[0]
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if e.size and (e.min() < 0 or e.max() >= n):
        raise ValueError("edge indices out of range")
    w = np.broadcast_to(np.asarray(weight, dtype=np.float64), (e.shape[0],)).copy()
    if np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ValueError("pairwise weights must be finite and non-negative")
    u = u - u.min(axis=1, keepdims=True)
    g = maxflow.Graph[float](n, max(e.shape[0], 1))
    nodes = g.add_nodes(n)
    g.add_grid_tedges(np.asarray(nodes), u[:, 0], u[:, 1])  # source cap, sink cap
    if e.shape[0]:
        g.add_edges(e[:, 0].astype(np.int32), e[:, 1].astype(np.int32), w, w)
    g.maxflow()
    sink_side = g.get_grid_segments(np.asarray(nodes))
    return ~np.asarray(sink_side, dtype=bool)


def potts_edges(edges: np.ndarray, normals: np.ndarray, min_dot: float = -0.5) -> np.ndarray:
    """The edges (E', 2) of ``edges`` (E, 2) whose endpoints' normals (P, 3) have an inner
    product of at least ``min_dot`` (unit normals assumed; see "Thin walls")."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    n = np.asarray(normals, dtype=np.float64)
    if n.ndim != 2 or n.shape[1] != 3:
        raise ValueError(f"normals must have shape (P, 3), got {n.shape}")
    if e.size and (e.min() < 0 or e.max() >= n.shape[0]):
        raise ValueError("edge indices out of range")
    if not -1.0 <= min_dot <= 1.0:
        raise ValueError(f"min_dot must lie in [-1, 1], got {min_dot}")
    dots = np.einsum("ij,ij->i", n[e[:, 0]], n[e[:, 1]])
    return e[dots >= min_dot]


def _n_distinct(X: np.ndarray, cap: int) -> int:
    """min(cap, number of distinct rows of X (n, D)), by at most ``cap`` passes over X."""
    differs = np.ones(X.shape[0], bool)
    row = X[0]
    found = 1
    while found < cap:
        differs &= (X != row).astype(np.float64) @ np.ones(X.shape[1]) > 0
        rest = np.flatnonzero(differs)
        if rest.size == 0:
            break
        row = X[rest[0]]
        found += 1
    return found


def _fit_gmm(X: np.ndarray, n_components: int, reg_covar: float, seed: int,
             min_weight: float = 0.0, max_iter: int = 200) -> Mixture:
    m = max(1, _n_distinct(X, n_components))
    while True:
        gmm = fit_gmm(X, m, reg_covar=reg_covar, seed=seed, max_iter=max_iter)
        if m == 1 or gmm.weights.min() >= min_weight:
            return gmm
        m -= 1


def _unaries(X: np.ndarray, fg: np.ndarray, n_components: int, reg_covar: float,
             seed: int, min_weight: float = 0.0, class_weights: bool = False) -> np.ndarray:
    g_fg = _fit_gmm(X[fg], n_components, reg_covar, seed, min_weight)
    g_bg = _fit_gmm(X[~fg], n_components, reg_covar, seed, min_weight)
    u = np.stack([-g_bg.score_samples(X), -g_fg.score_samples(X)], axis=1)
    if class_weights:  # -log(n_l / N), the labelled mixture's weights ("Why small parts spread")
        n_fg = int(np.count_nonzero(fg))
        u -= np.log(np.array([fg.size - n_fg, n_fg], np.float64) / fg.size)[None, :]
    return u


class UnaryCache:
    """The unaries of one feature matrix X (P, D), memoised by segmentation.

    The unaries of a segmentation depend only on X, the segmentation and the mixture settings,
    so every `grabcut` run on one cloud (one per interaction seed) can share them: runs from
    different seeds often pass through the same segmentations (they converge to the same
    part), and a run that alternates between two segmentations re-fits nothing.
    """

    def __init__(self, X: np.ndarray) -> None:
        self.X = np.asarray(X, dtype=np.float64)
        self._store: dict[tuple, np.ndarray] = {}
        self.hits = 0
        self.misses = 0

    def unaries(self, fg: np.ndarray, *settings) -> np.ndarray:
        """(P, 2) unaries of the segmentation ``fg`` (P,) bool (a copy: callers may edit it)."""
        key = (np.packbits(fg).tobytes(), *settings)
        u = self._store.get(key)
        if u is None:
            self.misses += 1
            u = _unaries(self.X, fg, *settings)
            self._store[key] = u
        else:
            self.hits += 1
        return u.copy()


_POOL: ThreadpoolController | None = None


def _one_thread():
    """A context limiting BLAS to one thread (small problems: faster, and much faster on a
    loaded machine); the library scan is done once per process."""
    global _POOL
    if _POOL is None:
        _POOL = ThreadpoolController()
    return _POOL.limit(limits=1)


def grabcut(X: np.ndarray, edges: np.ndarray, seed: np.ndarray, *, n_components: int = 3,
            pairwise: float = 1.0, max_iter: int = 30, hard_seed: bool = True,
            background: np.ndarray | None = None, reg_covar: float = 1.0,
            min_weight: float = 0.1, class_weights: bool = False,
            random_state: int = 0, cache: UnaryCache | None = None,
            refit: str = "kmeans") -> GrabCutResult:
    """Segment the foreground part of a cloud, starting from a seed mask.

    X (P, D) per-point features (see `grabcut_features`), edges (E, 2) kNN graph, seed (P,) bool
    initial foreground (hard constraint unless ``hard_seed=False``), background (P,) bool optional
    hard background. Iterates GMM re-fit and min-cut until the labels stop changing.
    ``class_weights``: the unaries carry ``-log(n_l / N)``, the sides' shares of the points
    (default False: the two models weigh equally; see "Why small parts spread"). ``cache``: a
    `UnaryCache` of this X, shared by the runs on one cloud (the result is the same without;
    used by ``refit="kmeans"`` only). ``refit``: ``"warm"`` (Rother et al.'s re-fit, one hard-EM
    step from the previous mixtures) or ``"kmeans"`` (a fresh k-means + EM fit per cut); see
    "Re-fitting the mixtures".
    """
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"X must have shape (P, D), got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("features contain non-finite values")
    n = X.shape[0]
    sd = np.asarray(seed, dtype=bool)
    if sd.shape != (n,):
        raise ValueError(f"seed must have shape ({n},), got {sd.shape}")
    if not sd.any():
        raise ValueError("the seed selects no point")
    bg_hard = np.zeros(n, bool) if background is None else np.asarray(background, dtype=bool)
    if bg_hard.shape != (n,):
        raise ValueError(f"background must have shape ({n},), got {bg_hard.shape}")
    if np.any(bg_hard & sd):
        raise ValueError("seed and background overlap")
    if pairwise < 0:
        raise ValueError("pairwise coefficient must be non-negative")
    if refit not in REFITS:
        raise ValueError(f"refit must be one of {REFITS}, got {refit!r}")
    if cache is None:
        cache = UnaryCache(X)
    elif cache.X.shape != X.shape or not (cache.X is X or np.array_equal(cache.X, X)):
        raise ValueError("the UnaryCache was made for another feature matrix")
    settings = (n_components, reg_covar, random_state, min_weight, class_weights)
    with _one_thread():
        if refit == "kmeans":
            def unaries(fg: np.ndarray) -> np.ndarray:
                return cache.unaries(fg, *settings)
        else:
            unaries = _WarmUnaries(X, *settings).unaries
        return _grabcut(X, edges, sd, bg_hard, unaries, pairwise, max_iter, hard_seed)


class _WarmUnaries:
    """Rother et al.'s re-fit: the mixtures of the first call from k-means alone, those of every
    later call by one `hard_em_step` of each side's previous mixture on its new points."""

    def __init__(self, X: np.ndarray, n_components: int, reg_covar: float, seed: int,
                 min_weight: float, class_weights: bool) -> None:
        self.X, self.k, self.reg, self.seed = X, n_components, reg_covar, seed
        self.min_weight, self.class_weights = min_weight, class_weights
        self.wlp: tuple[np.ndarray, np.ndarray] | None = None  # (bg, fg), (P, K) each

    def unaries(self, fg: np.ndarray) -> np.ndarray:
        X = self.X
        if self.wlp is None:
            sides = [_fit_gmm(X[s], self.k, self.reg, self.seed, self.min_weight, max_iter=0)
                     for s in (~fg, fg)]
        else:
            sides = [hard_em_step(X[s], w[s], self.reg, self.min_weight)
                     for s, w in zip((~fg, fg), self.wlp, strict=True)]
        self.wlp = tuple(g.weighted_log_prob(X) for g in sides)
        u = np.stack([-logsumexp_rows(w) for w in self.wlp], axis=1)
        if self.class_weights:
            n_fg = int(np.count_nonzero(fg))
            u -= np.log(np.array([fg.size - n_fg, n_fg], np.float64) / fg.size)[None, :]
        return u


def _grabcut(X: np.ndarray, edges: np.ndarray, sd: np.ndarray, bg_hard: np.ndarray,
             unaries, pairwise: float, max_iter: int, hard_seed: bool) -> GrabCutResult:
    labels = sd.copy()
    energies: list[float] = []
    converged = False
    degenerate = False
    n_iter = 0
    for _ in range(max_iter):
        if labels.all() or not labels.any():
            degenerate = True
            log.debug("grabcut: one side is empty after %d cuts", n_iter)
            break
        unary = unaries(labels)
        if hard_seed:
            unary[sd, 0] = _HARD
            unary[sd, 1] = 0.0
        unary[bg_hard, 1] = _HARD
        unary[bg_hard, 0] = 0.0
        new = min_cut(unary, edges, pairwise)
        n_iter += 1
        energies.append(energy(new, unary, edges, pairwise))
        if np.array_equal(new, labels):
            converged = True
            break
        labels = new
    if not labels.any():  # only possible with soft seeds: keep the last non-empty answer
        labels = sd.copy()
        degenerate = True
    return GrabCutResult(labels=labels, seed=sd, n_iter=n_iter, converged=converged,
                         degenerate=degenerate, energies=energies)

"""Meta features ϕ_j ∈ R^8 of each object feature, per skill component (paper Sec. III-B).

For feature j with part position p_jf and direction d_jf at the segment start, p'_jf and d'_jf
at its end (the direction turns with the object: d'_jf = R_e R_sᵀ d_jf), hand positions p_h and
p'_h, and the component's direction d_a ∈ {e_x, e_y, e_z} (constant over the segment)::

    ϕ1 = ‖p_jf − p_h‖²         ϕ4 = ‖p'_jf − p'_h‖²
    ϕ2 = (d_aᵀ(p_jf − p_h))²    ϕ5 = (d_aᵀ(p'_jf − p'_h))²
    ϕ3 = |d_aᵀ d_jf|            ϕ6 = |d_aᵀ d'_jf|
    ϕ7 = +1 (position feature) or −1 (size feature)
    ϕ8 = 1 (bias)

Layouts (float64 numpy): one demo gives meta (3, M, 8), the leading axis the component
x, y, z. A task's N demos stack into Φ (M, N) (paper's [Φ]_ji = φ_ji) and meta (3, N, M, 8):
component-major, so ``meta[c]`` is the (N, M, 8) block that
:meth:`skillprior.prior.MetaPrior.skill_prior` averages over demos (→ (3, M) priors).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from skillprior.features.object import FeatureInfo, ObjectParts, object_features
from skillprior.names import COMPONENTS

N_META = 8
"""Meta features per feature and component (ϕ1 … ϕ8); equals skillprior.prior.N_META."""

N_COMPONENTS = len(COMPONENTS)
"""Translational skill components x, y, z (rotations use one constant feature: not here)."""


def _check_infos(infos, name: str) -> list[FeatureInfo]:
    if isinstance(infos, (str, bytes)) or not isinstance(infos, Sequence):
        raise ValueError(f"{name}: expected a sequence of FeatureInfo, got {type(infos)}")
    for j, info in enumerate(infos):
        if not isinstance(info, FeatureInfo):
            raise ValueError(f"{name}[{j}]: expected a FeatureInfo, got {type(info).__name__}")
    return list(infos)


def meta_features(infos: Sequence[FeatureInfo]) -> np.ndarray:
    """The 8 meta features of each feature for each component: (3, M, 8) float64.

    infos: the M :class:`FeatureInfo` of one demo's segment (from :func:`object_features`).
    ``[c, j]`` is ϕ_j for the component d_a = e_c (c = 0, 1, 2 for x, y, z).
    """
    infos = _check_infos(infos, "infos")
    m = len(infos)
    out = np.empty((N_COMPONENTS, m, N_META))
    if m == 0:
        return out
    p = np.array([f.part_start for f in infos])  # (M, 3)
    p_end = np.array([f.part_end for f in infos])
    d = np.array([f.direction_start for f in infos])
    d_end = np.array([f.direction_end for f in infos])
    h = np.array([f.hand_start for f in infos])
    h_end = np.array([f.hand_end for f in infos])
    sign = np.array([f.sign for f in infos])
    if not all(np.isfinite(a).all() for a in (p, p_end, d, d_end, h, h_end)):
        raise ValueError("infos: geometry contains NaN or infinite values")

    rel, rel_end = p - h, p_end - h_end  # (M, 3); d_aᵀ x = x[:, c] for d_a = e_c
    out[:, :, 0] = (rel**2).sum(axis=1)
    out[:, :, 1] = (rel**2).T
    out[:, :, 2] = np.abs(d).T
    out[:, :, 3] = (rel_end**2).sum(axis=1)
    out[:, :, 4] = (rel_end**2).T
    out[:, :, 5] = np.abs(d_end).T
    out[:, :, 6] = sign
    out[:, :, 7] = 1.0
    return out


class SegmentFeatures(NamedTuple):
    """One demo's segment: values (M,), meta (3, M, 8), infos (M FeatureInfo)."""

    values: np.ndarray
    meta: np.ndarray
    infos: list[FeatureInfo]


def segment_features(
    hand_positions, objects: Sequence[ObjectParts], start: int, end: int
) -> SegmentFeatures:
    """:func:`object_features` and :func:`meta_features` of one demo's segment in one call."""
    values, infos = object_features(hand_positions, objects, start, end)
    return SegmentFeatures(values, meta_features(infos), infos)


class StackedFeatures(NamedTuple):
    """A task's N demos: phi (M, N), meta (3, N, M, 8), infos (N tuples of M FeatureInfo).

    The infos' :attr:`FeatureInfo.key` (name, object, part, kind, axis) agree across demos;
    their geometry is each demo's own.
    """

    phi: np.ndarray
    meta: np.ndarray
    infos: tuple[tuple[FeatureInfo, ...], ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.infos[0])


def stack_demos(demos: Sequence[SegmentFeatures | tuple]) -> StackedFeatures:
    """Stack N demos' (values (M,), meta (3, M, 8), infos) into Φ (M, N) and meta (3, N, M, 8).

    Raises ValueError if there are no demos, if shapes disagree with the infos, or if a demo's
    features (names, objects, parts, kinds, axes, in order) differ from demo 0's — e.g. a demo
    whose objects have a different number of parts.
    """
    if isinstance(demos, (str, bytes)) or not isinstance(demos, Sequence) or not demos:
        raise ValueError("demos: expected a non-empty sequence of (values, meta, infos)")
    phis, metas, all_infos = [], [], []
    ref: list[tuple] | None = None
    for i, demo in enumerate(demos):
        try:
            values, meta, infos = demo
        except (TypeError, ValueError) as err:
            raise ValueError(f"demos[{i}]: expected (values, meta, infos), got {err}") from err
        infos = _check_infos(infos, f"demos[{i}].infos")
        m = len(infos)
        values = np.asarray(values, dtype=np.float64)
        meta = np.asarray(meta, dtype=np.float64)
        if values.shape != (m,):
            raise ValueError(f"demos[{i}].values: expected shape ({m},), got {values.shape}")
        if meta.shape != (N_COMPONENTS, m, N_META):
            raise ValueError(
                f"demos[{i}].meta: expected shape ({N_COMPONENTS}, {m}, {N_META}), got {meta.shape}"
            )
        if not (np.isfinite(values).all() and np.isfinite(meta).all()):
            raise ValueError(f"demos[{i}]: values or meta contain NaN or infinite values")
        keys = [f.key for f in infos]
        if ref is None:
            ref = keys
        elif keys != ref:
            pairs = enumerate(zip(keys, ref, strict=False))
            diff = next((j for j, (a, b) in pairs if a != b), None)
            where = (
                f"feature {diff} is {keys[diff][0]!r}, demo 0 has {ref[diff][0]!r}"
                if diff is not None
                else f"it has {len(keys)} features, demo 0 has {len(ref)}"
            )
            raise ValueError(
                f"demos[{i}]: its features differ from demos[0]'s ({where}); all demos of a "
                "task need the same objects and numbers of parts"
            )
        phis.append(values)
        metas.append(meta)
        all_infos.append(tuple(infos))
    phi = np.stack(phis, axis=1)  # (M, N)
    meta = np.stack(metas, axis=1)  # (3, N, M, 8)
    return StackedFeatures(phi, meta, tuple(all_infos))

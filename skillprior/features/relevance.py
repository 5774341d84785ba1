"""Ground-truth relevance labels γ and the meta prior's training pool (paper Sec. V-B).

In the paper the relevant features of each skill were labelled by hand. In our simulation the
demonstrator moves the hand so that each component's goal is a known linear function of
ground-truth part features; those rules *are* the labels (the simulated stand-in for the
paper's human labels). A rule is, per component ``"x" | "y" | "z"``, a list of terms::

    {"object": "o2", "part": "top", "kind": "pos" | "len", "axis": "x" | "y" | "z", "coef": 0.5}

naming the object (1-based, o1 the held object), its ground-truth part by name (a task part:
``"whole"`` or one of the object's affordance parts), the feature's
kind and axis, and its coefficient (other keys are ignored). A term with ``coef == 0`` does not
make anything relevant; a component absent from ``rules`` has no relevant feature. This is the
format of ``TaskData.relevance[skill]`` in :mod:`skillprior.data.hdf5`.

An object's features are those of its whole (feature part 1) and of its labelled parts
(:mod:`skillprior.features.object`), so its ground-truth part names list the whole first
(``("whole", "tip")``). Features computed on ground-truth parts map directly (feature part
``i + 1`` is ``part_names[i]``). Features computed on extracted parts go through
``part_match``: for each object and each of its feature parts (the whole first, matched to
``"whole"``), the ground-truth part it overlaps most (an affordance part, by IoU of their point
sets) or ``None``. A term is then relevant for every feature part of that object whose match is
the term's part.
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from skillprior.features.meta import N_COMPONENTS, N_META
from skillprior.features.object import FeatureInfo
from skillprior.names import AXES, KINDS

TERM_KEYS = frozenset({"object", "part", "kind", "axis", "coef"})


class UnmatchedTermWarning(UserWarning):
    """A rule term's ground-truth part is the best match of no extracted part (it labels none)."""


def _object_index(obj, name: str, n_objects: int) -> int:
    """0-based index from ``"o1"``, ``"o2"``, …"""
    if not (isinstance(obj, str) and obj.startswith("o") and obj[1:].isdigit()):
        raise ValueError(f"{name}: expected an object like 'o1', 'o2', got {obj!r}")
    k = int(obj[1:]) - 1
    if not 0 <= k < n_objects:
        raise ValueError(f"{name}: {obj!r} is not one of the {n_objects} objects o1 … o{n_objects}")
    return k


def _check_part_names(part_names_of_objects) -> list[tuple[str, ...]]:
    name = "part_names_of_objects"
    if isinstance(part_names_of_objects, (str, bytes)) or not isinstance(
        part_names_of_objects, Sequence
    ):
        raise ValueError(f"{name}: expected one sequence of part names per object")
    out = []
    for k, names in enumerate(part_names_of_objects):
        if isinstance(names, (str, bytes)) or not isinstance(names, Sequence):
            raise ValueError(f"{name}[{k}]: expected a sequence of part names, got {names!r}")
        names = tuple(names)
        if not all(isinstance(n, str) for n in names) or len(set(names)) != len(names):
            raise ValueError(f"{name}[{k}]: part names must be distinct strings, got {names}")
        out.append(names)
    return out


def _parts_in_infos(infos: Sequence[FeatureInfo], n_objects: int) -> list[int]:
    """Number of parts of each object in ``infos`` (they must be 1 … n, each complete)."""
    parts: list[set[int]] = [set() for _ in range(n_objects)]
    for j, f in enumerate(infos):
        if not isinstance(f, FeatureInfo):
            raise ValueError(f"infos[{j}]: expected a FeatureInfo, got {type(f).__name__}")
        if not 1 <= f.object <= n_objects:
            raise ValueError(
                f"infos[{j}]: feature {f.name!r} is on o{f.object}, but part_names_of_objects "
                f"has {n_objects} objects"
            )
        parts[f.object - 1].add(f.part)
    counts = []
    for k, p in enumerate(parts):
        if p != set(range(1, len(p) + 1)):
            raise ValueError(f"infos: o{k + 1} has parts {sorted(p)}, expected 1 … {len(p)}")
        counts.append(len(p))
    return counts


def _check_match(part_match, gt_names, n_extracted) -> list[list[int | None]]:
    """part_match as, per object, a list (one per extracted part) of gt part indices or None."""
    name = "part_match"
    if isinstance(part_match, (str, bytes)) or not isinstance(part_match, Sequence):
        raise ValueError(f"{name}: expected one sequence per object")
    if len(part_match) != len(gt_names):
        raise ValueError(
            f"{name}: has {len(part_match)} objects, part_names_of_objects has {len(gt_names)}"
        )
    out = []
    for k, (match, names) in enumerate(zip(part_match, gt_names, strict=True)):
        if isinstance(match, (str, bytes)) or not isinstance(match, Sequence):
            raise ValueError(f"{name}[{k}]: expected a sequence (one entry per extracted part)")
        if len(match) != n_extracted[k]:
            raise ValueError(
                f"{name}[{k}]: has {len(match)} entries, but infos have {n_extracted[k]} "
                f"feature parts (the whole and the extracted parts) for o{k + 1}"
            )
        row: list[int | None] = []
        for i, g in enumerate(match):
            if g is None:
                row.append(None)
            elif isinstance(g, str):
                if g not in names:
                    raise ValueError(f"{name}[{k}][{i}]: {g!r} is not a part of o{k + 1}: {names}")
                row.append(names.index(g))
            elif isinstance(g, numbers.Integral) and not isinstance(g, bool):
                if not 0 <= int(g) < len(names):
                    raise ValueError(
                        f"{name}[{k}][{i}]: gt part index {g} is outside 0 … {len(names) - 1}"
                    )
                row.append(int(g))
            else:
                raise ValueError(
                    f"{name}[{k}][{i}]: expected a gt part name, index or None, got {g!r}"
                )
        out.append(row)
    return out


def relevance_labels(
    rules: Mapping[str, Sequence[Mapping]],
    infos: Sequence[FeatureInfo],
    part_names_of_objects: Sequence[Sequence[str]],
    part_match: Sequence[Sequence[str | int | None]] | None = None,
    on_unmatched: str = "raise",
) -> np.ndarray:
    """Ground-truth relevance γ (3, M) bool: ``[c, j]`` is True iff feature j enters the rule of
    component c (x, y, z) with a non-zero coefficient.

    Args:
        rules: component → list of terms (see the module docstring).
        infos: the M :class:`FeatureInfo` of the task (any one demo's; their keys agree).
        part_names_of_objects: per object o1, o2, …, its ground-truth part names, the whole
            first (e.g. :attr:`skillprior.sim.tasks.task.Task.task_part_names`).
        part_match: ``None`` if ``infos`` were computed on ground-truth parts (feature part
            i + 1 ↔ ``part_names[i]``; every object's feature-part count must equal its number
            of names); else per object, per feature part (the whole first), the ground-truth
            part (name or index) it stands for, or ``None`` if it overlaps none.
        on_unmatched: what to do when a term's ground-truth part is the best match of no
            extracted part (its feature does not exist): ``"raise"`` (ValueError) or ``"warn"``
            (:class:`UnmatchedTermWarning`, the term labels nothing).
    """
    if on_unmatched not in ("raise", "warn"):
        raise ValueError(f"on_unmatched: expected 'raise' or 'warn', got {on_unmatched!r}")
    gt_names = _check_part_names(part_names_of_objects)
    if isinstance(infos, (str, bytes)) or not isinstance(infos, Sequence):
        raise ValueError(f"infos: expected a sequence of FeatureInfo, got {type(infos)}")
    n_parts = _parts_in_infos(infos, len(gt_names))
    if part_match is None:
        for k, (n, names) in enumerate(zip(n_parts, gt_names, strict=True)):
            if n != len(names):
                raise ValueError(
                    f"infos: o{k + 1} has {n} parts but part_names_of_objects[{k}] names "
                    f"{len(names)} ({names}); pass part_match for extracted parts"
                )
        # part i (1-based in infos) is gt part i − 1
        match = [list(range(len(names))) for names in gt_names]
    else:
        match = _check_match(part_match, gt_names, n_parts)

    if not isinstance(rules, Mapping):
        raise ValueError(f"rules: expected a mapping component → terms, got {type(rules)}")
    unknown = set(rules) - set(AXES)
    if unknown:
        raise ValueError(f"rules: unknown components {sorted(unknown)}; expected x, y, z")

    index = {(f.object, f.part, f.kind, f.axis): j for j, f in enumerate(infos)}
    labels = np.zeros((N_COMPONENTS, len(infos)), dtype=bool)
    for comp, terms in rules.items():
        c = AXES.index(comp)
        if isinstance(terms, (str, bytes, Mapping)) or not isinstance(terms, Sequence):
            raise ValueError(f"rules[{comp!r}]: expected a list of terms, got {type(terms)}")
        for t, term in enumerate(terms):
            where = f"rules[{comp!r}][{t}]"
            if not isinstance(term, Mapping) or not TERM_KEYS <= set(term):
                got = sorted(term) if isinstance(term, Mapping) else term
                raise ValueError(f"{where}: expected keys {sorted(TERM_KEYS)}, got {got}")
            k = _object_index(term["object"], f"{where}.object", len(gt_names))
            part = term["part"]
            if part not in gt_names[k]:
                raise ValueError(
                    f"{where}.part: {part!r} is not a part of {term['object']}: {gt_names[k]}"
                )
            if term["kind"] not in KINDS:
                raise ValueError(f"{where}.kind: expected one of {KINDS}, got {term['kind']!r}")
            if term["axis"] not in AXES:
                raise ValueError(f"{where}.axis: expected one of {AXES}, got {term['axis']!r}")
            coef = term["coef"]
            if isinstance(coef, bool) or not isinstance(coef, numbers.Real):
                raise ValueError(f"{where}.coef: expected a number, got {coef!r}")
            if not math.isfinite(coef):
                raise ValueError(f"{where}.coef: is not finite ({coef})")
            if coef == 0:
                continue
            g = gt_names[k].index(part)
            hits = [i for i, m in enumerate(match[k]) if m == g]
            if not hits:
                msg = (
                    f"{where}: ground-truth part {part!r} of {term['object']} is the best match "
                    "of no extracted part, so its feature does not exist"
                )
                if on_unmatched == "raise":
                    raise ValueError(msg)
                warnings.warn(msg + "; the term labels nothing", UnmatchedTermWarning, 2)
            for i in hits:
                j = index.get((k + 1, i + 1, term["kind"], term["axis"]))
                if j is None:
                    name = f"{term['kind']}_o{k + 1}_p{i + 1}_{term['axis']}"
                    raise ValueError(f"infos: has no feature {name!r}, needed by {where}")
                labels[c, j] = True
    return labels


class MetaPool(NamedTuple):
    """The meta prior's pool: meta_features (n, 8) float64, labels (n,) bool, and origin (n, 4)
    int64 = (skill, component, demo, feature) of each row."""

    meta_features: np.ndarray
    labels: np.ndarray
    origin: np.ndarray


def meta_prior_pool(skills: Sequence[tuple]) -> MetaPool:
    """Pool the earlier skills' labelled meta features for the meta prior.

    Args:
        skills: one ``(meta, labels)`` per earlier skill, meta (3, N, M, 8) as from
            :func:`skillprior.features.stack_demos` (N and M may differ between skills), labels
            (3, M) bool or 0/1 as from :func:`relevance_labels`.

    Returns:
        a :class:`MetaPool` with one row per (skill, component, demo, feature), in that order
        (n = Σ 3·N·M); feed ``meta_features`` and ``labels`` to
        :func:`skillprior.prior.select_training_set`.

    Why per demo: the prior of a skill is the mean over its demos of the per-demo prior
    σ(ϕᵀθ) (paper Sec. V-B; :meth:`MetaPrior.skill_prior`), so θ is fitted on the same per-demo
    meta features it is applied to; the demos differ in geometry (positions, rotations), and each
    demo's instance carries the skill's label (relevance is a property of the skill, not of the
    demo). Averaging the meta features over demos first would fit a different function and drop
    that spread. A skill with more demos weighs more in the pool.
    """
    if isinstance(skills, (str, bytes)) or not isinstance(skills, Sequence) or not skills:
        raise ValueError("skills: expected a non-empty sequence of (meta, labels)")
    rows, ys, origins = [], [], []
    for s, skill in enumerate(skills):
        try:
            meta, labels = skill
        except (TypeError, ValueError) as err:
            raise ValueError(f"skills[{s}]: expected (meta, labels), got {err}") from err
        meta = np.asarray(meta)
        if meta.ndim != 4 or meta.shape[0] != N_COMPONENTS or meta.shape[3] != N_META:
            raise ValueError(
                f"skills[{s}]: meta must have shape ({N_COMPONENTS}, N, M, {N_META}), "
                f"got {meta.shape}"
            )
        if not np.issubdtype(meta.dtype, np.number) or not np.isfinite(meta).all():
            raise ValueError(f"skills[{s}]: meta must be finite real numbers")
        _, n, m, _ = meta.shape
        labels = np.asarray(labels)
        if labels.shape != (N_COMPONENTS, m):
            raise ValueError(
                f"skills[{s}]: labels must have shape ({N_COMPONENTS}, {m}), got {labels.shape}"
            )
        if labels.dtype != np.bool_:
            if not np.issubdtype(labels.dtype, np.number) or not np.isin(labels, (0, 1)).all():
                raise ValueError(f"skills[{s}]: labels must be bool or 0/1")
            labels = labels.astype(bool)
        rows.append(meta.astype(np.float64).reshape(-1, N_META))
        ys.append(np.broadcast_to(labels[:, None, :], (N_COMPONENTS, n, m)).reshape(-1))
        c, i, j = np.meshgrid(np.arange(N_COMPONENTS), np.arange(n), np.arange(m), indexing="ij")
        origins.append(np.stack([np.full(c.size, s), c.ravel(), i.ravel(), j.ravel()], axis=1))
    return MetaPool(
        np.concatenate(rows),
        np.concatenate(ys),
        np.concatenate(origins).astype(np.int64),
    )

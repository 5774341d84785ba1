"""The priors a skill's features are selected with (``PriorSpec.kind``), and their pools:

* ``"meta"``: the meta-level prior, IRLS on a training set drawn from a pool of earlier skills'
  labelled meta features (``training_set="paper"``: half of the positives and as many
  negatives, :func:`skillprior.prior.select_training_set`; ``"all"``: the whole pool); the
  skill's prior is the mean over its training demos of the per-demo priors.
  ``calibration="base_rate"`` (not the paper's) shifts its logits from the training set's
  positive fraction to the pool's (:func:`skillprior.prior.case_control_offset`). It is the
  default of kind ``"meta"`` (``PriorSpec("meta")``, what a user trains a new skill with: the
  balanced training set's base rate ½ is known to be wrong for a new skill, whose features are
  about 9 % relevant); the paper's protocol is ``calibration="none"`` (:data:`PAPER_META`, the
  paper-reproduction experiments' ``meta`` row; the calibrated one is their
  :data:`CALIBRATED_NAME` row).
* ``"uniform"``: p(γ_j = 1) = c with c the fraction of relevant (feature, component) pairs over
  the pool's skills (``c`` fixes it instead).
* ``"ground_truth"``: no sampling; the rule's features are selected.
* ``"all"``: no sampling; every feature that varies across the demos is selected (its weights
  are then the minimum-norm least squares).

The first two go through SSVS (:mod:`skillprior.learn.batch`).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from skillprior.data.skill_data import SkillData
from skillprior.features import MetaPool, meta_prior_pool
from skillprior.learn.regression import varying
from skillprior.learn.streams import draw_seed
from skillprior.learn.task_skills import one_torch_thread
from skillprior.prior import (
    CALIBRATIONS,
    DEFAULT_RIDGE,
    IRLSConvergenceWarning,
    MetaPrior,
    select_training_set,
)

PRIOR_KINDS = ("meta", "uniform", "ground_truth", "all")
SAMPLED = ("meta", "uniform")
TRAINING_SETS = ("paper", "all")
PRIOR_KEYS = frozenset({"kind", "ridge", "training_set", "c", "calibration"})
"""The keys of a ``conf/prior/*.yaml`` mapping (:meth:`PriorSpec.from_config`)."""
DEFAULT_CALIBRATION = {"meta": "base_rate"}
"""The calibration a kind gets when none is given (the others: ``"none"``)."""
CALIBRATED_NAME = "meta_calibrated"
"""The paper-reproduction experiments' name for the calibrated meta prior (their ``meta`` is
the paper's, :data:`PAPER_META`)."""


@dataclass(frozen=True)
class PriorSpec:
    """One prior to compare: its kind and settings (see the module docstring)."""

    kind: str
    ridge: float = DEFAULT_RIDGE
    training_set: str = "paper"
    c: float | None = None
    calibration: str | None = None  # None: DEFAULT_CALIBRATION of the kind

    def __post_init__(self):
        if self.calibration is None:
            object.__setattr__(self, "calibration", DEFAULT_CALIBRATION.get(self.kind, "none"))
        if self.kind not in PRIOR_KINDS:
            raise ValueError(f"prior kind: expected one of {PRIOR_KINDS}, got {self.kind!r}")
        if self.training_set not in TRAINING_SETS:
            raise ValueError(f"training_set: expected one of {TRAINING_SETS}, "
                             f"got {self.training_set!r}")
        if self.calibration not in CALIBRATIONS:
            raise ValueError(f"calibration: expected one of {CALIBRATIONS}, "
                             f"got {self.calibration!r}")
        if self.calibration != "none" and self.kind != "meta":
            raise ValueError(f"calibration: {self.calibration!r} calibrates only the meta prior, "
                             f"not kind {self.kind!r}")

    @classmethod
    def from_config(cls, cfg: Mapping | str) -> PriorSpec:
        """From a ``conf/prior/*.yaml`` mapping (``kind`` plus settings) or a kind name."""
        if isinstance(cfg, str):
            return cls(cfg)
        cfg = dict(cfg)
        unknown = sorted(set(cfg) - PRIOR_KEYS)
        if unknown:
            raise ValueError(f"prior config: unknown key(s) {unknown}; expected some of "
                             f"{sorted(PRIOR_KEYS)}")
        if "kind" not in cfg:
            raise ValueError(f"prior config: no 'kind' (one of {PRIOR_KINDS}) in {cfg!r}")
        return cls(kind=cfg["kind"], ridge=float(cfg.get("ridge", DEFAULT_RIDGE)),
                   training_set=cfg.get("training_set", "paper"),
                   c=None if cfg.get("c") is None else float(cfg["c"]),
                   calibration=cfg.get("calibration"))

    @property
    def sampled(self) -> bool:
        return self.kind in SAMPLED

    @property
    def row_name(self) -> str:
        """Its name in a paper-reproduction experiment's results: the kind, and
        :data:`CALIBRATED_NAME` for the calibrated meta prior (the paper's is ``meta``)."""
        return CALIBRATED_NAME if self.kind == "meta" and self.calibration != "none" \
            else self.kind


PAPER_META = PriorSpec("meta", calibration="none")
"""The paper's meta prior (balanced training set, no calibration)."""


def prior_specs(priors: Mapping[str, PriorSpec | Mapping | str] | Sequence[str]
                ) -> dict[str, PriorSpec]:
    """name → PriorSpec from a mapping of specs or configs, or a list of kinds (names = kinds,
    each with its kind's defaults: ``"meta"`` is the calibrated meta prior)."""
    if isinstance(priors, Mapping):
        return {name: c if isinstance(c, PriorSpec) else PriorSpec.from_config(c)
                for name, c in priors.items()}
    return {k: PriorSpec(k) for k in priors}


def paper_specs(priors: Mapping[str, PriorSpec | Mapping | str] | Sequence[str]
                ) -> dict[str, PriorSpec]:
    """:func:`prior_specs` for the paper-reproduction experiments: a bare ``"meta"`` (a list
    entry or a mapping's string value) is the paper's meta prior (:data:`PAPER_META`) and a bare
    :data:`CALIBRATED_NAME` the calibrated one; specs and configs are taken as they are."""
    named = {"meta": PAPER_META, CALIBRATED_NAME: PriorSpec("meta", calibration="base_rate")}
    if not isinstance(priors, Mapping):
        priors = {k: k for k in priors}
    return prior_specs({n: named.get(c, c) if isinstance(c, str) else c
                        for n, c in priors.items()})


def pool(skills: Mapping[str, SkillData], names: Sequence[str],
         labels: Mapping[str, np.ndarray] | None = None,
         demos: Mapping[str, Sequence[int]] | None = None) -> tuple[MetaPool, list[str]]:
    """The meta prior's pool from the skills ``names`` (all their demos unless ``demos``).

    ``labels`` replaces the ground truth per skill (e.g. earlier selections); returns the pool
    (its ``origin[:, 0]`` indexes ``names``) and ``names``.
    """
    if not names:
        raise ValueError("the meta prior's pool is empty (no earlier skills)")
    rows = []
    for n in names:
        meta = skills[n].meta if demos is None or n not in demos else skills[n].meta[:, demos[n]]
        rows.append((meta, skills[n].labels if labels is None else labels[n]))
    return meta_prior_pool(rows), list(names)


def fit_meta_prior(p: MetaPool, seed: int, spec: PriorSpec) -> MetaPrior:
    """IRLS on the pool's training set (``spec.training_set``), drawn with ``seed``; with
    ``spec.calibration="base_rate"`` corrected to the pool's relevant fraction (its rows')."""
    x = torch.as_tensor(p.meta_features)
    y = torch.as_tensor(p.labels)
    c = float(y.double().mean()) if spec.calibration == "base_rate" else None
    with one_torch_thread(), warnings.catch_warnings():
        if spec.training_set == "paper":
            train = select_training_set(x, y, int(seed))
            x, y = train.meta_features, train.labels
        warnings.simplefilter("ignore", IRLSConvergenceWarning)
        return MetaPrior().fit(x, y, ridge=spec.ridge, population_rate=c)


def relevant_fraction(label_sets: Sequence[np.ndarray]) -> float:
    """Fraction of relevant (feature, component) pairs over the given (3, M) label arrays."""
    total = sum(int(np.asarray(lab).size) for lab in label_sets)
    if total == 0:
        raise ValueError("no labels to take the relevant fraction of")
    return sum(int(np.asarray(lab).sum()) for lab in label_sets) / total


def clip_prob(c: float, eps: float = 1e-3) -> float:
    """c kept strictly inside (0, 1) (a pool with no or only relevant features)."""
    return float(min(max(c, eps), 1.0 - eps))


class PoolCache:
    """Leave-task-out pools and uniform constants per target skill, computed once."""

    def __init__(self, skills: Mapping[str, SkillData]):
        self.skills = skills
        self._pools: dict[str, tuple[MetaPool, list[str]]] = {}

    def pool(self, target: str) -> tuple[MetaPool, list[str]]:
        """The pool of the skills of every task but ``target``'s (ground-truth labels)."""
        if target not in self._pools:
            others = [s for s, d in self.skills.items() if d.task != self.skills[target].task]
            if not others:
                raise ValueError(f"skill {target!r}: no skills of other tasks to learn the "
                                 "meta prior (or the uniform c) from; load other tasks' files "
                                 "(the experiment app's pool_tasks)")
            self._pools[target] = pool(self.skills, others)
        return self._pools[target]

    def uniform_c(self, target: str) -> float:
        _, names = self.pool(target)
        return clip_prob(relevant_fraction([self.skills[n].labels for n in names]))


def skill_priors(skills: Mapping[str, SkillData], target: str, demos: np.ndarray,
                 specs: Mapping[str, PriorSpec], rng: np.random.Generator, cache: PoolCache,
                 fits: dict | None = None
                 ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, float]]:
    """For one target skill and its training ``demos``: the sampled priors' p(γ = 1) (3, M),
    the fixed selections (3, M) bool of ``ground_truth`` / ``all``, and the uniform c used.

    The meta prior is fitted on the other tasks' skills (leave-task-out) with a training set
    drawn from ``rng``; its skill prior is the mean over ``demos`` of the per-demo priors.
    ``fits``, if given, receives {prior: (the training set's seed, the fitted MetaPrior)} of
    the meta priors.
    """
    sd = skills[target]
    probs, fixed, used_c = {}, {}, {}
    for name, spec in specs.items():
        if spec.kind == "meta":
            p, _ = cache.pool(target)
            seed = draw_seed(rng)
            prior = fit_meta_prior(p, seed, spec)
            if fits is not None:
                fits[name] = (seed, prior)
            with one_torch_thread():
                probs[name] = prior.skill_prior(torch.as_tensor(sd.meta[:, demos])).numpy()
        elif spec.kind == "uniform":
            c = cache.uniform_c(target) if spec.c is None else clip_prob(spec.c)
            used_c[name] = c
            probs[name] = np.full(sd.labels.shape, c)
        elif spec.kind == "ground_truth":
            fixed[name] = sd.labels.copy()
        else:  # all
            fixed[name] = np.broadcast_to(varying(sd.phi[:, demos]), sd.labels.shape).copy()
    return probs, fixed, used_c

"""What every experiment shares: the priors, a padded SSVS batch, and the regression.

Priors (``PriorSpec.kind``):

* ``"meta"``: the meta-level prior, IRLS on a training set drawn from a pool of earlier skills'
  labelled meta features (``training_set="paper"``: half of the positives and as many
  negatives, :func:`skillprior.prior.select_training_set`; ``"all"``: the whole pool); the
  skill's prior is the mean over its training demos of the per-demo priors.
  ``calibration="base_rate"`` (not the paper's) shifts its logits from the training set's
  positive fraction to the pool's (:func:`skillprior.prior.case_control_offset`).
* ``"uniform"``: p(γ_j = 1) = c with c the fraction of relevant (feature, component) pairs over
  the pool's skills (``c`` fixes it instead).
* ``"ground_truth"``: no sampling; the rule's features are selected.
* ``"all"``: no sampling; every feature that varies across the demos is selected (its weights
  are then the minimum-norm least squares).

The first two go through SSVS. :class:`SSVSBatch` gathers any number of problems with different
numbers of features M into ONE :func:`skillprior.ssvs.select_features` call: each problem is
padded to the largest M with features that are constant (zero) across the demos, which the
sampler flags as constant and never selects; their rows of Φ are zero, so they change neither
the likelihood nor any other feature's conditional. Their prior is :data:`PAD_PRIOR`, the
smallest the priors give (:data:`skillprior.prior.meta.PROB_EPS`): a padded feature then leaves
γ = 1 in the first sweep and stays at 0 (each sweep still draws its uniform, so every other
draw is the same), where with ½ it flipped every other sweep and each flip cost the sampler a
refactorisation that changes nothing (the results do not depend on it, tested bit for bit).
"""

from __future__ import annotations

import inspect
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from skillprior.features import MetaPool, meta_prior_pool
from skillprior.learn.task_skills import SkillData, one_torch_thread
from skillprior.names import COMPONENTS, FEATURES_PER_PART
from skillprior.prior import (
    CALIBRATIONS,
    DEFAULT_RIDGE,
    PROB_EPS,
    IRLSConvergenceWarning,
    MetaPrior,
    select_training_set,
)
from skillprior.ssvs import select_features
from skillprior.ssvs.preprocess import CONSTANT_RTOL, standardise

PRIOR_KINDS = ("meta", "uniform", "ground_truth", "all")
SAMPLED = ("meta", "uniform")
TRAINING_SETS = ("paper", "all")
PAD_PRIOR = PROB_EPS
"""The prior of the features a problem is padded with (module docstring)."""
SSVS_PASSED = ("phi", "w_target", "prior", "seed", "progress")
"""select_features arguments the experiments set themselves (never from the ssvs config)."""
SSVS_INTS = ("num_samples", "warmup", "num_chains")


def ssvs_keys() -> tuple[str, ...]:
    """The settings :func:`select_features` accepts (its keyword arguments but
    :data:`SSVS_PASSED`), read from its signature, so a new option (e.g. a ``scaling`` of Φ and
    W̃) in ``conf/ssvs/*.yaml`` reaches it without a list to keep in step here."""
    params = inspect.signature(select_features).parameters
    return tuple(k for k, p in params.items() if k not in SSVS_PASSED
                 and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD))


PRIOR_KEYS = frozenset({"kind", "ridge", "training_set", "c", "calibration"})
"""The keys of a ``conf/prior/*.yaml`` mapping (:meth:`PriorSpec.from_config`)."""


@dataclass(frozen=True)
class PriorSpec:
    """One prior to compare: its kind and settings (see the module docstring)."""

    kind: str
    ridge: float = DEFAULT_RIDGE
    training_set: str = "paper"
    c: float | None = None
    calibration: str = "none"

    def __post_init__(self):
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
                   calibration=cfg.get("calibration", "none"))

    @property
    def sampled(self) -> bool:
        return self.kind in SAMPLED


def prior_specs(priors: Mapping[str, Mapping | str] | Sequence[str]) -> dict[str, PriorSpec]:
    """name → PriorSpec from a mapping of configs or a list of kinds (names = kinds)."""
    if isinstance(priors, Mapping):
        return {name: PriorSpec.from_config(c) for name, c in priors.items()}
    return {k: PriorSpec(k) for k in priors}


def ssvs_kwargs(cfg: Mapping | None) -> dict:
    """The :func:`select_features` settings of a ``conf/ssvs/*.yaml`` mapping: every key its
    signature accepts (:func:`ssvs_keys`; null values and other keys dropped), the sweep counts
    as ints."""
    cfg = dict(cfg or {})
    out = {k: cfg[k] for k in ssvs_keys() if k in cfg and cfg[k] is not None}
    for k in SSVS_INTS:
        if k in out:
            out[k] = int(out[k])
    return out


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


def world_structure(skills: Mapping[str, SkillData], names: Sequence[str]) -> dict:
    """The structure of the world the skills ``names`` come from (issue 9's figures).

    * ``features_per_component``: M, the rows of Φ, averaged over the skills (every component
      of a skill has the same M features; paper: 25–31, "375 to 465 parameters" = 3 · 5 · M);
    * ``parts_per_scene``: M / :data:`FEATURES_PER_PART` (6: position and size along x, y, z),
      averaged over the skills of each task and then over the tasks (paper: ~4.5);
    * ``relevant_fraction``: relevant (feature, component) pairs over all pairs of the skills
      (paper: 9.97 %).

    Also ``per_task`` {task: {parts_per_scene, features_per_component, relevant_fraction}} and
    ``n_skills``.
    """
    if not names:
        raise ValueError("world_structure: no skills")
    by_task: dict[str, list[str]] = {}
    for n in names:
        by_task.setdefault(skills[n].task, []).append(n)
    per_task = {}
    for task, ns in by_task.items():
        m = float(np.mean([skills[n].n_features for n in ns]))
        per_task[task] = {"parts_per_scene": m / FEATURES_PER_PART,
                          "features_per_component": m,
                          "relevant_fraction": relevant_fraction([skills[n].labels for n in ns])}
    return {
        "parts_per_scene": float(np.mean([t["parts_per_scene"] for t in per_task.values()])),
        "features_per_component": float(np.mean([skills[n].n_features for n in names])),
        "relevant_fraction": relevant_fraction([skills[n].labels for n in names]),
        "n_skills": len(names),
        "per_task": per_task,
    }


def clip_prob(c: float, eps: float = 1e-3) -> float:
    """c kept strictly inside (0, 1) (a pool with no or only relevant features)."""
    return float(min(max(c, eps), 1.0 - eps))


@dataclass
class SSVSBatch:
    """Problems gathered for one :func:`select_features` call, padded to a common M."""

    phis: list = field(default_factory=list)
    ws: list = field(default_factory=list)
    priors: list = field(default_factory=list)
    result: object = None
    seconds: float = 0.0  # wall time of the select_features call(s)
    pad_prior: float = PAD_PRIOR  # the padded features' prior (no effect on any result)

    def add(self, phi: np.ndarray, w_target: np.ndarray, prior: np.ndarray) -> int:
        """One problem: phi (M, N), w_target (N, K+1), prior (M,); returns its index."""
        phi, w, pr = np.asarray(phi, float), np.asarray(w_target, float), np.asarray(prior, float)
        if phi.ndim != 2 or w.shape[0] != phi.shape[1] or pr.shape != (phi.shape[0],):
            raise ValueError(f"problem shapes phi {phi.shape}, w_target {w.shape}, "
                             f"prior {pr.shape} do not fit (M, N), (N, K+1), (M,)")
        if self.ws and (w.shape != self.ws[0].shape):
            raise ValueError(f"all problems need the same (N, K+1); got {w.shape}, "
                             f"first {self.ws[0].shape}")
        self.phis.append(phi)
        self.ws.append(w)
        self.priors.append(pr)
        return len(self.phis) - 1

    def __len__(self) -> int:
        return len(self.phis)

    def run(self, seed: int = 0, progress: bool = False, **ssvs) -> SSVSBatch:
        """Select the features of every problem in one call."""
        if not self.phis:
            return self
        m = max(p.shape[0] for p in self.phis)
        n = self.phis[0].shape[1]
        phi = np.zeros((len(self), m, n))
        prior = np.full((len(self), m), self.pad_prior)
        for i, (p, pr) in enumerate(zip(self.phis, self.priors, strict=True)):
            phi[i, : p.shape[0]] = p
            prior[i, : p.shape[0]] = pr
        tic = time.perf_counter()
        self.result = select_features(phi, np.stack(self.ws), prior, seed=int(seed),
                                      progress=progress, **ssvs)
        self.seconds += time.perf_counter() - tic
        return self

    def selected(self, i: int) -> np.ndarray:
        """(M,) bool: the features selected for problem ``i``."""
        return self.result.selected[i, : self.phis[i].shape[0]].numpy()

    def inclusion_prob(self, i: int) -> np.ndarray:
        return self.result.inclusion_prob[i, : self.phis[i].shape[0]].numpy()

    def coefficients(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Raw-scale weights (M, K+1) and intercept (K+1,) of problem ``i``'s regression."""
        m = self.phis[i].shape[0]
        return (self.result.weights[i, :m].numpy(), self.result.intercept[i].numpy())


def varying(phi, min_std: float = 0.0) -> np.ndarray:
    """(..., M) bool: features whose std across the demos (phi (..., M, N)) exceeds ``min_std``
    (in the features' unit, m) — and the sampler's relative constant test."""
    phi = np.asarray(phi, float)
    std, mean = phi.std(axis=-1), phi.mean(axis=-1)
    return (std > CONSTANT_RTOL * (1.0 + np.abs(mean))) & (std > min_std)


def regress(phi, w_target, selected, min_std: float = 0.0, rtol: float | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """Least squares (minimum norm) of W̃ on the selected features, as SSVS's final fit does.

    phi (..., M, N), w_target (..., N, K+1), selected (..., M) bool → raw-scale weights
    (..., M, K+1) (zero where not selected or constant across the demos) and intercepts
    (..., K+1), so that w̃ ≈ intercept + Σ_j weights_j φ_j. Both are standardised across the
    demos first (:func:`skillprior.ssvs.preprocess.standardise`), so the minimum-norm solution
    of an under-determined fit (e.g. all features, M > N) does not depend on the features' units.

    ``min_std`` > 0 also leaves out selected features that vary by less than that across the
    demos (:func:`varying`): standardising a feature that moves by 0.1 mm (point-cloud noise
    on a rigid grasp) blows it up to unit variance, and with N = 5 demos its weight then fits
    the residual noise and extrapolates by metres in a scene where it differs.

    ``rtol``: the pseudo-inverse drops singular values of the standardised design below
    ``rtol`` × the largest (truncated-SVD least squares). With k = N − 1 selected features the
    plain least squares interpolates the N demos exactly, and two nearly collinear features then
    get huge opposite weights (measured: a 120 m goal error in one pour trial); ``rtol=0.01``
    removes those directions. ``None``: torch's default (machine precision).

    With ``min_std=0, rtol=None`` this is exactly the regression :func:`select_features` ends
    with.
    """
    sel = np.asarray(selected, bool)
    if min_std > 0:
        sel = sel & varying(phi, min_std)
    with one_torch_thread():
        return _regress(np.asarray(phi, float), w_target, sel, rtol)


def _regress(phi, w_target, sel, rtol=None):
    prob = standardise(phi, w_target, np.full(sel.shape, 0.5), scaling="column")
    s = torch.as_tensor(sel.reshape(-1, sel.shape[-1])) & ~prob.constant
    design = (prob.phi * s[..., None]).transpose(-1, -2)  # (B, N, M)
    pinv = torch.linalg.pinv(design) if rtol is None else torch.linalg.pinv(design, rtol=rtol)
    beta = pinv @ prob.w_target
    weights = beta * prob.w_std[:, None, :] / prob.phi_std[:, :, None] * s[..., None]
    intercept = prob.w_mean - torch.einsum("bm,bmk->bk", prob.phi_mean, weights)
    shape = prob.batch_shape
    return (weights.reshape(*shape, *weights.shape[-2:]).numpy(),
            intercept.reshape(*shape, intercept.shape[-1]).numpy())


def rng_for(seed: int, *keys: int) -> np.random.Generator:
    """A numpy generator for one (seed, repetition, skill, ...) cell: independent streams."""
    return np.random.default_rng([int(seed), *(int(k) for k in keys)])


def draw_seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**62))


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
                 specs: Mapping[str, PriorSpec], rng: np.random.Generator, cache: PoolCache
                 ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, float]]:
    """For one target skill and its training ``demos``: the sampled priors' p(γ = 1) (3, M),
    the fixed selections (3, M) bool of ``ground_truth`` / ``all``, and the uniform c used.

    The meta prior is fitted on the other tasks' skills (leave-task-out) with a training set
    drawn from ``rng``; its skill prior is the mean over ``demos`` of the per-demo priors.
    """
    sd = skills[target]
    probs, fixed, used_c = {}, {}, {}
    for name, spec in specs.items():
        if spec.kind == "meta":
            p, _ = cache.pool(target)
            prior = fit_meta_prior(p, draw_seed(rng), spec)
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


def add_skill_problems(batch: SSVSBatch, sd, demos, probs: Mapping) -> dict[str, list[int]]:
    """Queue one SSVS problem per prior and component of skill ``sd`` on the demos ``demos``;
    returns prior → the components' tickets in ``batch``."""
    phi = sd.phi[:, demos]
    return {name: [batch.add(phi, sd.w_target[c][demos], probs[name][c])
                   for c in range(len(COMPONENTS))] for name in probs}

"""Self-improvement of a learned skill: episodic policy search over its selected weights (CMA-ES).

The paper (Sec. VI) proposes refining executed skills by policy search. Here the search moves a
chosen set of a :class:`~skillprior.skill.Skill`'s entries — by default the goal weights
(basis 0) of the features selected per component and each component's constant (the bias) —
and nothing else: unselected weights, the Gaussians' weights, the selection, the constants and
the feature names stay exactly as they were.

>>> coords = search_coordinates(skill)                 # (N, 3) rows (feature m, component d, k)
>>> scales = goal_step_scales(skill, coords, phi)      # (N,) from the demos' features (M, demos)
>>> result = refine(skill, coords, reward, seed=0, budget=32, population=8, scales=scales)
>>> result.skill, result.history, result.evaluations

A coordinate is a row ``(m, d, k)``: ``skill.weights[m, d, k]`` for ``m >= 0`` and
``skill.bias[d, k]`` for ``m = -1`` (the constant feature). The search is CMA-ES
(:mod:`cma`, Hansen's implementation) maximising ``reward``, in the coordinates divided by
``scales`` (so the initial step size is 1 in every scaled coordinate, the distribution starts
isotropic there: ``sigma0 = 1``). Its random numbers come from a ``numpy`` Generator seeded with
``seed`` (never the global state), so one seed gives one result whatever else draws numbers.

The returned skill is the search distribution's final **mean** (CMA's ``xfavorite``), not the
best candidate seen: with a noisy reward (a 0/1 success in a random scene) the best single
evaluation is biased upwards (the winner's curse), while the mean is what the ranked updates
estimate. The mean is not checked here: on a noisy reward it drifts (one generation moves it by
about σ/√μ_eff, 0.6 σ at 8 candidates, even when the reward ranks at random), so a caller that
must not return a worse skill compares it with the start on the same scenes (the refinement
experiment's acceptance rule, :func:`skillprior.experiments.refinement.accept`). The budget
counts reward evaluations (candidates); ``budget // population`` generations run, never more.

The step-size rule (:func:`goal_step_scales`, fixed before any measurement): one standard
deviation of the search distribution moves the goal of component d by ``step`` (default 1 cm,
the order of the tasks' success bands) at the demos' features, shared among the component's
``n_d`` coordinates: scale = ``step / sqrt(n_d)`` for the bias and ``step / (rms(φ_m) ·
sqrt(n_d))`` for feature m's weight (rms over the demos' values of φ_m).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skillprior.skill import Skill

BIAS = -1
"""The feature index of a coordinate that is the skill's constant (``skill.bias[d, k]``)."""


@dataclass
class Generation:
    """One generation of the search: its candidates' rewards, the distribution after the
    update (mean in the skill's coordinates, step size ``sigma``) and the evaluations so far."""

    index: int
    rewards: list[float]
    mean: list[float]
    sigma: float
    evaluations: int

    def as_dict(self) -> dict[str, Any]:
        return {"generation": self.index, "rewards": self.rewards,
                "mean_reward": float(np.mean(self.rewards)),
                "best_reward": float(np.max(self.rewards)), "mean": self.mean,
                "sigma": self.sigma, "evaluations": self.evaluations}


@dataclass
class RefineResult:
    """The refined skill (the final mean), the start and final coordinates, the history."""

    skill: Skill
    coordinates: np.ndarray  # (N, 3) int64
    start: np.ndarray  # (N,)
    final: np.ndarray  # (N,)
    history: list[Generation] = field(default_factory=list)
    evaluations: int = 0
    settings: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: settings, coordinates (names), start and final values, the history."""
        return {"settings": self.settings,
                "coordinates": coordinate_names(self.skill, self.coordinates),
                "start": self.start.tolist(), "final": self.final.tolist(),
                "evaluations": self.evaluations,
                "history": [g.as_dict() for g in self.history]}


# --------------------------------------------------------------------------------------------
# Coordinates of a skill
# --------------------------------------------------------------------------------------------


def search_coordinates(skill: Skill, *, bias: bool = True, basis: Sequence[int] = (0,)
                       ) -> np.ndarray:
    """(N, 3) int64 rows (m, d, k): per component d, the bias (m = :data:`BIAS`, if ``bias``)
    and every selected feature m, for each basis index k of ``basis`` (0: the goal offset;
    1..K: the Gaussians' weights)."""
    k1 = skill.bias.shape[1]
    basis = list(basis)
    if not basis or any(not isinstance(k, int | np.integer) or not 0 <= k < k1 for k in basis):
        raise ValueError(f"basis: expected indices in [0, {k1}), got {basis!r}")
    rows = []
    selected = skill.selected.numpy()
    for d in range(len(skill.components)):
        for k in basis:
            if bias:
                rows.append((BIAS, d, int(k)))
            rows += [(int(m), d, int(k)) for m in np.flatnonzero(selected[d])]
    return np.asarray(rows, dtype=np.int64).reshape(-1, 3)


def check_coordinates(skill: Skill, coords) -> np.ndarray:
    """``coords`` as an (N, 3) int64 array, or ValueError: out of range, repeated, or a weight
    of a feature that is not selected for its component (the skill masks it: moving it would
    change nothing)."""
    c = np.asarray(coords)
    if c.ndim != 2 or c.shape[1] != 3 or len(c) == 0 or (
            c.size and not np.issubdtype(c.dtype, np.integer)):
        raise ValueError(f"coordinates: expected a non-empty (N, 3) integer array of (feature, "
                         f"component, basis), got shape {c.shape} and dtype {c.dtype}")
    c = c.astype(np.int64)
    m, d, k1 = len(skill.feature_names), len(skill.components), skill.bias.shape[1]
    bad = (c[:, 0] < BIAS) | (c[:, 0] >= m) | (c[:, 1] < 0) | (c[:, 1] >= d) | (c[:, 2] < 0) \
        | (c[:, 2] >= k1)
    if bad.any():
        raise ValueError(f"coordinates: rows {c[bad][:5].tolist()} are outside features "
                         f"[-1, {m}), components [0, {d}), basis [0, {k1})")
    if len(np.unique(c, axis=0)) != len(c):
        raise ValueError("coordinates: repeated rows")
    feat = c[c[:, 0] >= 0]
    unselected = ~skill.selected.numpy()[feat[:, 1], feat[:, 0]]
    if unselected.any():
        rows = feat[unselected][:5]
        names = [f"{skill.components[r[1]]}:{skill.feature_names[r[0]]}" for r in rows]
        raise ValueError(f"coordinates: {names} are weights of features the skill does not "
                         "select for that component")
    return c


def coordinate_names(skill: Skill, coords) -> list[str]:
    """``"<component>:<feature or bias>[k]"`` per row, e.g. ``"z:bias[0]"``."""
    return [f"{skill.components[d]}:{'bias' if m == BIAS else skill.feature_names[m]}[{k}]"
            for m, d, k in np.asarray(coords).tolist()]


def get_coordinates(skill: Skill, coords) -> np.ndarray:
    """(N,) float64: the skill's values at ``coords``."""
    c = check_coordinates(skill, coords)
    w, b = skill.weights.numpy(), skill.bias.numpy()
    return np.array([b[d, k] if m == BIAS else w[m, d, k] for m, d, k in c.tolist()])


def with_coordinates(skill: Skill, coords, values, metadata: dict | None = None) -> Skill:
    """A new skill equal to ``skill`` except at ``coords``, which take ``values`` (N,)."""
    c = check_coordinates(skill, coords)
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (len(c),) or not np.all(np.isfinite(v)):
        raise ValueError(f"values: expected {len(c)} finite numbers, got shape {v.shape}")
    w, b = skill.weights.clone(), skill.bias.clone()
    for (m, d, k), x in zip(c.tolist(), v.tolist(), strict=True):
        if m == BIAS:
            b[d, k] = x
        else:
            w[m, d, k] = x
    meta = dict(skill.metadata) if metadata is None else {**skill.metadata, **metadata}
    return Skill(list(skill.feature_names), list(skill.components), w, b, skill.selected.clone(),
                 skill.constants, skill.num_steps, meta)


def goal_step_scales(skill: Skill, coords, features, step: float = 0.01) -> np.ndarray:
    """(N,) the rule's per-coordinate scales (see the module docstring) for goal coordinates
    (k = 0); ``features`` (M, n) are the demos' raw features, ``step`` in m.

    A feature whose rms over the demos is 0 (it never varies from 0) gets the bias's scale
    divided by 1 m instead of by its rms (any finite scale; its weight cannot matter there).
    """
    c = check_coordinates(skill, coords)
    if not (isinstance(step, int | float) and math.isfinite(step) and step > 0):
        raise ValueError(f"step must be a finite number > 0 (m), got {step!r}")
    if (c[:, 2] != 0).any():
        raise ValueError("goal_step_scales: a rule for goal coordinates (basis 0) only; give "
                         "scales for the Gaussians' weights yourself")
    phi = np.asarray(features, dtype=np.float64)
    if phi.ndim != 2 or phi.shape[0] != len(skill.feature_names) or phi.shape[1] < 1:
        raise ValueError(f"features: expected (M, n) = ({len(skill.feature_names)}, n >= 1), "
                         f"got shape {phi.shape}")
    used = c[c[:, 0] >= 0, 0]
    if len(used) and not np.all(np.isfinite(phi[used])):
        raise ValueError("features: NaN or infinite values in a searched feature")
    per_component = np.bincount(c[:, 1], minlength=len(skill.components))
    out = np.empty(len(c))
    for i, (m, d, _) in enumerate(c.tolist()):
        base = step / math.sqrt(per_component[d])
        rms = 1.0 if m == BIAS else float(np.sqrt(np.mean(phi[m] ** 2)))
        out[i] = base / (rms if rms > 0 else 1.0)
    return out


# --------------------------------------------------------------------------------------------
# The search
# --------------------------------------------------------------------------------------------


def _finite_rewards(values, n: int) -> list[float]:
    try:
        r = np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        raise ValueError(f"reward: expected numbers, got {values!r}") from err
    if len(r) != n:
        raise ValueError(f"reward: expected {n} values (one per candidate), got {len(r)}")
    if not np.all(np.isfinite(r)):
        raise ValueError(f"reward: NaN or infinite values {r.tolist()}")
    return r.tolist()


def refine(skill: Skill, coords, reward: Callable, *, seed: int, budget: int,
           population: int = 8, scales=None, sigma0: float = 1.0, batched: bool = False,
           callback: Callable[[Generation], None] | None = None) -> RefineResult:
    """CMA-ES over ``skill`` at ``coords`` maximising ``reward``; see the module docstring.

    ``reward(skill) -> float`` per candidate, or with ``batched`` ``reward([skills]) ->
    [floats]`` once per generation (e.g. every candidate in the same scenes: common random
    numbers). ``budget``: reward evaluations at most (≥ ``population``); ``population`` ≥ 2
    candidates per generation; ``scales`` (N,) > 0 (default ones): the search runs in
    ``coords / scales`` from ``sigma0``. ``callback(generation)`` after each update.
    """
    import cma

    c = check_coordinates(skill, coords)
    n = len(c)
    for name, v, low in (("seed", seed, 0), ("budget", budget, 1), ("population", population, 2)):
        if not isinstance(v, int | np.integer) or isinstance(v, bool) or v < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
    if budget < population:
        raise ValueError(f"budget ({budget} evaluations) is less than one generation "
                         f"(population {population})")
    if not (isinstance(sigma0, int | float) and math.isfinite(sigma0) and sigma0 > 0):
        raise ValueError(f"sigma0 must be a finite number > 0, got {sigma0!r}")
    scales = np.ones(n) if scales is None else np.asarray(scales, dtype=np.float64)
    if scales.shape != (n,) or not np.all(np.isfinite(scales)) or not np.all(scales > 0):
        raise ValueError(f"scales: expected {n} finite numbers > 0, got {scales!r}")

    start = get_coordinates(skill, c)
    rng = np.random.default_rng(np.random.SeedSequence(int(seed)))
    # the loop below runs its generations whatever cma's stopping criteria would say
    opts = {"popsize": int(population), "seed": float("nan"), "verbose": -9,
            "verb_log": 0, "verb_disp": 0, "randn": lambda *shape: rng.standard_normal(shape)}
    # the search runs in z = (x - start) / scales, from z = 0
    es = cma.CMAEvolutionStrategy(np.zeros(n), float(sigma0), opts)
    generations = budget // population
    history: list[Generation] = []
    evaluations = 0

    def skill_at(z) -> Skill:
        return with_coordinates(skill, c, start + scales * np.asarray(z))

    for g in range(generations):
        zs = es.ask()
        candidates = [skill_at(z) for z in zs]
        if batched:
            rewards = _finite_rewards(reward(candidates), len(candidates))
        else:
            rewards = [_finite_rewards([reward(s)], 1)[0] for s in candidates]
        evaluations += len(candidates)
        es.tell(zs, [-r for r in rewards])  # cma minimises
        mean = start + scales * np.asarray(es.mean)
        gen = Generation(g, rewards, mean.tolist(), float(es.sigma), evaluations)
        history.append(gen)
        if callback is not None:
            callback(gen)
    final = start + scales * np.asarray(es.mean)
    settings = {"method": "CMA-ES", "cma": cma.__version__, "seed": int(seed),
                "budget": int(budget), "population": int(population),
                "generations": generations, "sigma0": float(sigma0),
                "scales": scales.tolist(), "result": "final mean"}
    refined = with_coordinates(skill, c, final,
                               metadata={"refined": {k: settings[k] for k in
                                                     ("method", "seed", "budget", "population",
                                                      "generations")}})
    return RefineResult(refined, c, start, final, history, evaluations, settings)


def scaled_distance(a: Skill, b: Skill, coords, scales) -> float:
    """‖(a − b) / scales‖ at ``coords``: how far two skills are in the search's units."""
    da = get_coordinates(a, coords) - get_coordinates(b, coords)
    return float(np.linalg.norm(da / np.asarray(scales, dtype=np.float64)))


__all__ = ["BIAS", "Generation", "RefineResult", "check_coordinates", "coordinate_names",
           "get_coordinates", "goal_step_scales", "refine", "scaled_distance",
           "search_coordinates", "with_coordinates"]

"""The trial loop every experiment shares: priors per split, one SSVS batch, the selections.

A :class:`Split` is one trial of one skill: its data, its training demos and the cell's random
stream after the split's draws (:func:`draw_demos`). :func:`run_trials` takes the splits in order
and, for each, fits its priors (``fit``: by default :class:`SpecPriors`, the priors of a set of
:class:`~skillprior.learn.priors.PriorSpec`), queues one SSVS problem per sampled prior and
component in ONE :class:`~skillprior.learn.batch.SSVSBatch`, runs it, and returns per split a
:class:`Trial`: the selections (3, M) of every prior (sampled or fixed), the sampled priors'
p(γ = 1) and posterior inclusion probabilities.

The splits may come from a generator: each is fitted as it comes, so its draws, its errors and
a progress bar over it keep the order of the loop that yields it.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skillprior.data.skill_data import SkillData
from skillprior.learn.batch import SSVSBatch, add_skill_problems, ssvs_kwargs
from skillprior.learn.priors import PoolCache, PriorSpec, skill_priors


@dataclass(frozen=True)
class Split:
    """One trial of one skill: ``data`` (the skill's, possibly imputed), the training
    ``demos`` (n,) and ``rng``, the cell's stream after the split's draws (the priors draw from
    it next); ``tag``: the caller's label of the trial (e.g. its repetition), handed back."""

    skill: str
    data: SkillData
    demos: np.ndarray
    rng: np.random.Generator
    tag: Any = None


@dataclass(frozen=True)
class Priors:
    """What a prior fit gives one split: ``probs`` {prior: p(γ = 1) (3, M)} for SSVS,
    ``fixed`` {prior: (3, M) bool} selected without sampling, ``info`` anything else to keep
    (e.g. the uniform c)."""

    probs: Mapping[str, np.ndarray]
    fixed: Mapping[str, np.ndarray] = field(default_factory=dict)
    info: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Trial:
    """One split's outcome: ``selected`` {prior: (3, M) bool} for every prior (in the fit's
    order: sampled, then fixed), ``inclusion_prob`` and ``prior`` {prior: (3, M)} for the
    sampled ones, and the fit's ``info``."""

    split: Split
    selected: dict[str, np.ndarray]
    inclusion_prob: dict[str, np.ndarray]
    prior: dict[str, np.ndarray]
    info: Mapping[str, Any]


@dataclass(frozen=True)
class TrialRun:
    """The trials in the splits' order, the number of SSVS problems and the sampler's seconds."""

    trials: list[Trial]
    n_problems: int
    seconds: float


class SpecPriors:
    """The priors ``specs`` of a split (:func:`~skillprior.learn.priors.skill_priors`:
    leave-task-out pools of ``skills``, computed once); ``info["uniform_c"]``: {prior: c},
    ``info["meta_fits"]``: {prior: (training-set seed, fitted MetaPrior)} of the meta priors."""

    def __init__(self, skills: Mapping[str, SkillData], specs: Mapping[str, PriorSpec]):
        self.skills = skills
        self.specs = specs
        self.cache = PoolCache(skills)

    def __call__(self, split: Split) -> Priors:
        skills = ({**self.skills, split.skill: split.data}
                  if split.data is not self.skills[split.skill] else self.skills)
        fits = {}
        probs, fixed, used_c = skill_priors(skills, split.skill, split.demos, self.specs,
                                            split.rng, self.cache, fits)
        return Priors(probs, fixed, {"uniform_c": used_c, "meta_fits": fits})


def draw_demos(rng: np.random.Generator, demos, size: int) -> np.ndarray:
    """``size`` of ``demos`` (an int n: range(n)) drawn without replacement, sorted."""
    return np.sort(rng.choice(demos, size=size, replace=False))


def run_trials(splits: Iterable[Split], fit: Callable[[Split], Priors], *, seed: int = 0,
               ssvs: Mapping | None = None, progress: bool = False) -> TrialRun:
    """Fit each split's priors, select the features of all in one SSVS batch (``seed``, the
    ``conf/ssvs`` settings ``ssvs``), and read the selections back (module docstring)."""
    batch = SSVSBatch()
    cells = []
    for split in splits:
        priors = fit(split)
        cells.append((split, priors,
                      add_skill_problems(batch, split.data, split.demos, priors.probs)))
    batch.run(seed=seed, progress=progress, **ssvs_kwargs(ssvs))
    trials = []
    for split, priors, tickets in cells:
        selected, inclusion, prior = {}, {}, {}
        for name, idx in tickets.items():
            selected[name] = np.stack([batch.selected(k) for k in idx])
            inclusion[name] = np.stack([batch.inclusion_prob(k) for k in idx])
            prior[name] = np.stack([batch.priors[k] for k in idx])
        trials.append(Trial(split, {**selected, **priors.fixed}, inclusion, prior, priors.info))
    return TrialRun(trials, len(batch), batch.seconds)


def _merged(a: Trial, b: Trial) -> Trial:
    """One split's trial with ``b``'s priors after ``a``'s (their info dicts merged per key)."""
    info = dict(a.info)
    for k, v in b.info.items():
        info[k] = {**info[k], **v} if isinstance(v, Mapping) and isinstance(
            info.get(k), Mapping) else info.get(k, v)
    return Trial(a.split, {**a.selected, **b.selected}, {**a.inclusion_prob, **b.inclusion_prob},
                 {**a.prior, **b.prior}, info)


def run_spec_trials(splits: Callable[[], Iterable[Split]], skills: Mapping[str, SkillData],
                    specs: Mapping[str, PriorSpec], *, together: Collection[str] | None = None,
                    seed: int = 0, ssvs: Mapping | None = None, progress: bool = False
                    ) -> TrialRun:
    """:func:`run_trials` of the ``specs`` (:class:`SpecPriors`) on ``splits()``: the priors
    named in ``together`` (None: all) in one SSVS batch, every other prior in a batch of its
    own on the same splits (``splits()`` is called again and must yield the same splits; each
    batch draws the priors' training sets afresh from the split's stream, so a meta prior
    outside ``together`` gets the same training set as the first one inside). Adding a prior
    outside ``together`` thus leaves the others' selections exactly as they were. Each split's
    trial holds every prior, in the order of ``specs``; problems and seconds are summed."""
    names = list(specs)
    groups = [[n for n in names if together is None or n in together]]
    groups += [[n] for n in names if together is not None and n not in together]
    runs = [run_trials(splits(), SpecPriors(skills, {n: specs[n] for n in g}), seed=seed,
                       ssvs=ssvs, progress=progress) for g in groups if g]
    trials = runs[0].trials
    for other in runs[1:]:
        trials = [_merged(a, b) for a, b in zip(trials, other.trials, strict=True)]
    return TrialRun(trials, sum(r.n_problems for r in runs), sum(r.seconds for r in runs))

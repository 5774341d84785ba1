"""One skill's arrays, as the method reads them: Φ, meta features, labels, W̃, start and goal.

:class:`SkillData` holds a skill's N demos (experiments pick subsets by index);
:func:`names_by_component` names a (3, M) selection's features per component.
:mod:`skillprior.learn.task_skills` builds them from task files.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from skillprior.names import COMPONENTS


def names_by_component(selected: np.ndarray, feature_names: Sequence[str]) -> dict:
    """The names of the selected features per component: ``selected`` (3, M) bool, one row per
    :data:`COMPONENTS` entry, ``feature_names`` (M,) → ``{"x": [names], "y": ..., "z": ...}``."""
    names = np.asarray(feature_names)
    return {c: names[selected[i]].tolist() for i, c in enumerate(COMPONENTS)}


@dataclass(frozen=True)
class SkillData:
    """One skill's N demos (all of them; experiments pick subsets by index).

    phi (M, N), meta (3, N, M, 8), labels (3, M) bool, w_target (3, N, K+1), start / goal
    (N, 3) the hand at the segment's first / last step (m, base_link), duration (N,) s;
    observed (M, N) bool or None (all observed): False where the feature's part was filled in
    by the part matching in that demo (extracted parts).
    """

    task: str
    skill: str
    feature_names: tuple[str, ...]
    phi: np.ndarray
    meta: np.ndarray
    labels: np.ndarray
    w_target: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    duration: np.ndarray
    parts: str = "oracle"
    observed: np.ndarray | None = None

    def __post_init__(self):
        if self.observed is not None:
            obs = np.asarray(self.observed)
            if obs.dtype != np.bool_ or obs.shape != self.phi.shape:
                raise ValueError(f"observed: expected a bool array of phi's shape "
                                 f"{self.phi.shape}, got {obs.dtype} {obs.shape}")

    @property
    def n_demos(self) -> int:
        return int(self.phi.shape[1])

    @property
    def n_unobserved(self) -> int:
        """How many (feature, demo) values the perception did not observe."""
        return 0 if self.observed is None else int((~self.observed).sum())

    def imputed(self, demos) -> SkillData:
        """This skill with every unobserved value of Φ (``observed`` False: a part the
        extraction did not find in that demo, filled in by the part matching) replaced by the
        mean of the feature's observed values over ``demos`` (the training demos; 0 where none
        of them observed it, so the feature is constant over them and never used).

        The same rule for training and test demos: a value the robot did not see neither pulls
        the fit nor moves a prediction. Returns ``self`` when everything was observed.
        """
        if self.observed is None or self.observed.all():
            return self
        demos = np.asarray(demos, dtype=np.int64)
        if demos.ndim != 1 or demos.size == 0 or demos.min() < 0 or demos.max() >= self.n_demos:
            raise ValueError(f"demos: expected a non-empty 1-D index into the {self.n_demos} "
                             f"demos, got {demos.tolist()}")
        obs = self.observed[:, demos]
        count = obs.sum(axis=1)
        mean = np.where(count > 0, (self.phi[:, demos] * obs).sum(axis=1) / np.maximum(count, 1),
                        0.0)
        phi = np.where(self.observed, self.phi, mean[:, None])
        return dataclasses.replace(self, phi=phi)

    @property
    def n_features(self) -> int:
        return int(self.phi.shape[0])

    def relevant(self) -> dict[str, list[str]]:
        """Per component, the names of the ground-truth relevant features."""
        return names_by_component(self.labels, self.feature_names)

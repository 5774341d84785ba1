"""The random streams of the trials: one numpy generator per cell, seeds drawn from it.
"""

from __future__ import annotations

import numpy as np


def rng_for(seed: int, *keys: int) -> np.random.Generator:
    """A numpy generator for one (seed, repetition, skill, ...) cell: independent streams."""
    return np.random.default_rng([int(seed), *(int(k) for k in keys)])


def draw_seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**62))

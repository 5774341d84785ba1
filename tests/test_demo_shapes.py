"""Demonstrations whose shape depends on the objects (issue 9, item 2).

The statistic (:mod:`skillprior.sim.teach.shape_check`): the leave-one-out R² of the standardised
DMP
shape parameters w̃_1..K on part features, against the same with the demos' features shuffled.
Checked against explicit leave-one-out refits, on known answers, and with a sabotaged teacher
whose via points ignore the objects (the statistic must then fall to the control's level).
"""

from __future__ import annotations

import numpy as np
import pytest

from skillprior.data import read_task
from skillprior.geometry import pose
from skillprior.sim.tasks import Waypoint, get_task
from skillprior.sim.tasks.motion import FINE_SPEED, REACTION, Manner, move_time
from skillprior.sim.teach.demonstrator import plan_path
from skillprior.sim.teach.shape_check import (
    loo_r2,
    planned_shapes,
    shape_report,
    shuffled_r2,
    standardise_columns,
)

MARGIN = 0.3
"""Rule stated before any result: the features must explain at least 30 % of the variance of
the shape parameters more than shuffled features do (mean over the components with features)."""


# --------------------------------------------------------------------------------------------
# the statistic
# --------------------------------------------------------------------------------------------


def _brute_loo(x, y, ridge):
    """Leave-one-out R² by refitting the ridge regression N times (independent reference)."""
    xs = standardise_columns(x)
    n = len(y)
    errors = []
    for i in range(n):
        keep = np.arange(n) != i
        design = np.c_[np.ones(keep.sum()), xs[keep]]
        penalty = np.diag([0.0] + [ridge] * xs.shape[1])
        beta = np.linalg.solve(design.T @ design + penalty, design.T @ y[keep])
        errors.append(y[i] - np.r_[1.0, xs[i]] @ beta)
    return 1.0 - np.sum(np.square(errors)) / np.sum((y - y.mean()) ** 2)


@pytest.mark.parametrize("ridge", [0.0, 1.0, 10.0])
def test_loo_r2_matches_refitting(ridge):
    rng = np.random.default_rng(3)
    x = rng.normal(size=(14, 3)) * [1.0, 0.01, 5.0] + [0.0, 0.7, -2.0]
    y = np.c_[x @ [1.0, 30.0, 0.1] + 0.5 * rng.normal(size=14), rng.normal(size=14)]
    got = loo_r2(x, y, ridge)
    for c in range(2):
        assert got[c] == pytest.approx(_brute_loo(x, y[:, c], ridge), abs=1e-10)


def test_loo_r2_known_answers():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(20, 2))
    assert loo_r2(x, 2.0 * x[:, 0] - x[:, 1] + 4.0, ridge=0.0) == pytest.approx(1.0)
    noise = rng.normal(size=(20, 50))
    r2 = loo_r2(x, noise)
    assert np.mean(r2) < 0.0  # pure noise: below zero on average (about −(p + 1)/N)
    assert np.isnan(loo_r2(x, np.ones(20)))  # a constant target has no variance to explain
    with pytest.raises(ValueError, match="x"):
        loo_r2(x[:5], noise)
    with pytest.raises(ValueError, match="ridge"):
        loo_r2(x, noise, ridge=-1.0)


def test_shuffled_control_separates_signal_from_noise():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(15, 2))
    y = np.c_[x[:, 0] + 0.2 * rng.normal(size=15), x[:, 1] - x[:, 0]]
    real, ctrl = loo_r2(x, y), shuffled_r2(x, y, 100, 0)
    assert np.all(real > 0.8) and np.all(ctrl < 0.1)
    unrelated = rng.normal(size=(15, 2))
    assert np.all(shuffled_r2(x, unrelated, 100, 0) < 0.1)


# --------------------------------------------------------------------------------------------
# the teacher's timing
# --------------------------------------------------------------------------------------------


def test_a_longer_move_takes_longer():
    a = np.zeros(3)
    times = [move_time(a, np.array([d, 0.0, 0.0])) for d in (0.0, 0.05, 0.1, 0.3)]
    assert times[0] == pytest.approx(REACTION) and np.all(np.diff(times) > 0)
    assert move_time(a, np.array([0.03, 0, 0]), FINE_SPEED) > move_time(a, np.array([0.03, 0, 0]))
    speeds = [d / t for d, t in zip((0.05, 0.1, 0.3), times[1:], strict=True)]
    assert np.all(np.diff(speeds) > 0)  # and is faster on average
    with pytest.raises(ValueError, match="speed"):
        move_time(a, a, 0.0)
    m = Manner.draw(np.random.default_rng(0))
    assert 0.8 <= m.margin <= 1.2 and np.all(np.abs(m.nudge()) <= 0.004 + 1e-12)


def test_the_pace_scales_the_whole_path_alone():
    """One pace factor per path: the segments' time shares stay those of the durations."""
    start = pose(None, (0.55, -0.2, 0.9))
    wps = [Waypoint(np.array([0.6, -0.1, 0.85]), 1.0), Waypoint(np.array([0.7, 0, 0.8]), 3.0,
                                                                stop=True)]
    totals, shares = [], []
    for seed in range(12):
        _, index = plan_path(start, wps, np.random.default_rng(seed), duration_jitter=0.0,
                             wobble_sd=0.0, pace_spread=0.15)
        totals.append(index[-1])
        shares.append(index[0] / index[-1])
    assert 0.85 * 4 * 30 - 1 <= min(totals) < max(totals) <= 1.15 * 4 * 30 + 1
    np.testing.assert_allclose(shares, 0.25, atol=0.02)
    with pytest.raises(ValueError, match="pace_spread"):
        plan_path(start, wps, np.random.default_rng(0), pace_spread=1.5)
    with pytest.raises(ValueError, match="duration"):
        plan_path(start, [Waypoint(np.zeros(3), 0.0)], np.random.default_rng(0))


# --------------------------------------------------------------------------------------------
# planned demonstrations (no rendering): the shape follows the objects; a sabotaged teacher's
# does not
# --------------------------------------------------------------------------------------------


def _explained(rep, which="rule"):
    cells = [v[which] for per in rep["skills"].values() for v in per.values() if which in v]
    return (np.mean([c["mean"] for c in cells]), np.mean([c["shuffled_mean"] for c in cells]))


@pytest.mark.parametrize("name", ["place", "cut"])
def test_planned_shapes_follow_the_objects(name):
    rep = shape_report(planned_shapes(name, n_per_set=6, seed=0), n_shuffles=100, task=name)
    real, ctrl = _explained(rep)
    assert real - ctrl >= MARGIN, (real, ctrl, rep["skills"])


class _Blind:
    """A sabotaged teacher: via points at random places, nothing to do with the objects (only
    the goal, the last way point, stays the rule's)."""

    def __init__(self, task):
        self.task = task

    def __getattr__(self, name):
        return getattr(self.task, name)

    def waypoints(self, ctx, goal, rng):
        start = ctx.hand[:3, 3]
        via = start + rng.uniform(-0.08, 0.08, 3)
        return [Waypoint(via, rng.uniform(0.6, 1.6)),
                Waypoint(goal, rng.uniform(0.6, 1.6), stop=True)]


def test_a_blind_teacher_scores_like_shuffled_features():
    """The control can fail: with via points that ignore the objects, the statistic drops to
    about the shuffled level (and well below what the real teacher reaches)."""
    task = get_task("place")
    blind = _Blind(task)
    rep = shape_report(planned_shapes(blind, n_per_set=6, seed=0), n_shuffles=100,
                       task="place")
    real, ctrl = _explained(rep)
    assert real - ctrl < MARGIN, (real, ctrl)


# --------------------------------------------------------------------------------------------
# recorded demonstrations (rendering, IK): the same on a few real demos
# --------------------------------------------------------------------------------------------


def test_recorded_shapes_follow_the_objects(rendered_task):
    """On conftest's rendered place file (6 demos, the one tests/test_tasks.py checks). Measured
    real − shuffled: 1.63 (1.35 on 3 demos per set). So few demos do not tell a blind teacher
    apart (its planned demos pass the margin for 5 of 8 seeds, at 2 or 3 per set): that is the
    planned tests' job (18 demos); this one checks that recording keeps the shape."""
    data = read_task(rendered_task("place", seed=0, n_per_set=2))
    rep = shape_report(data, n_shuffles=100)
    real, ctrl = _explained(rep)
    assert real - ctrl >= MARGIN, (real, ctrl, rep["skills"])

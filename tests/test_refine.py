"""skillprior.refine: CMA-ES over a skill's selected weights, checked against closed forms."""

import numpy as np
import pytest
import torch

from skillprior.refine import (
    BIAS,
    check_coordinates,
    coordinate_names,
    get_coordinates,
    goal_step_scales,
    refine,
    search_coordinates,
    with_coordinates,
)
from skillprior.skill import Skill

M = 6


def _skill(seed: int = 0) -> Skill:
    g = torch.Generator().manual_seed(seed)
    selected = torch.zeros(3, M, dtype=torch.bool)
    selected[0, 1] = selected[1, 2] = selected[2, 4] = selected[2, 5] = True
    weights = torch.randn(M, 3, 5, generator=g, dtype=torch.float64)
    bias = torch.randn(3, 5, generator=g, dtype=torch.float64)
    return Skill([f"f{i}" for i in range(M)], ["x", "y", "z"], weights, bias, selected,
                 metadata={"skill": "toy"})


def test_coordinates_are_the_bias_and_the_selected_goal_weights():
    skill = _skill()
    c = search_coordinates(skill)
    assert coordinate_names(skill, c) == ["x:bias[0]", "x:f1[0]", "y:bias[0]", "y:f2[0]",
                                          "z:bias[0]", "z:f4[0]", "z:f5[0]"]
    values = get_coordinates(skill, c)
    assert values[0] == skill.bias[0, 0] and values[5] == skill.weights[4, 2, 0]
    assert len(search_coordinates(skill, bias=False, basis=(0, 1))) == 8


def test_unselected_or_bad_coordinates_are_refused_by_name():
    skill = _skill()
    with pytest.raises(ValueError, match=r"x:f0.*does not select"):
        check_coordinates(skill, [[0, 0, 0]])
    with pytest.raises(ValueError, match="outside"):
        check_coordinates(skill, [[M, 0, 0]])
    with pytest.raises(ValueError, match="repeated"):
        check_coordinates(skill, [[BIAS, 0, 0], [BIAS, 0, 0]])
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        check_coordinates(skill, [1, 2, 3])


def _quadratic(skill, c, target, scales):
    def reward(s):
        return -float(np.sum(((get_coordinates(s, c) - target) / scales) ** 2))
    return reward


def test_cma_es_reaches_a_quadratic_rewards_known_optimum():
    skill = _skill()
    c = search_coordinates(skill)
    # an ill-scaled quadratic (scales from 1e-3 to 1): the scales make it a sphere for CMA-ES
    scales = np.logspace(-3, 0, len(c))
    target = get_coordinates(skill, c) + scales * np.linspace(-2.0, 2.0, len(c))
    res = refine(skill, c, _quadratic(skill, c, target, scales), seed=3, budget=800,
                 population=8, scales=scales)
    err = np.abs(res.final - target) / scales
    assert err.max() < 1e-3, err
    assert np.allclose(get_coordinates(res.skill, c), res.final)
    first, last = res.history[0].as_dict(), res.history[-1].as_dict()
    assert last["mean_reward"] > first["mean_reward"]
    # the same problem without the scales: CMA-ES must learn them and gets far less close
    plain = refine(skill, c, _quadratic(skill, c, target, scales), seed=3, budget=800,
                   population=8)
    assert (np.abs(plain.final - target) / scales).max() > err.max()


def test_nothing_outside_the_coordinates_moves():
    skill = _skill()
    c = search_coordinates(skill)
    target = get_coordinates(skill, c) + 1.0
    res = refine(skill, c, _quadratic(skill, c, target, np.ones(len(c))), seed=0, budget=64)
    moved_w = torch.zeros_like(skill.weights, dtype=torch.bool)
    moved_b = torch.zeros_like(skill.bias, dtype=torch.bool)
    for m, d, k in c.tolist():
        (moved_b[d, k] if m == BIAS else moved_w[m, d, k]).fill_(True)
    assert torch.equal(res.skill.weights[~moved_w], skill.weights[~moved_w])
    assert torch.equal(res.skill.bias[~moved_b], skill.bias[~moved_b])
    assert not torch.equal(res.skill.weights[moved_w], skill.weights[moved_w])
    assert torch.equal(res.skill.selected, skill.selected)
    assert res.skill.feature_names == skill.feature_names
    assert res.skill.metadata["skill"] == "toy" and res.skill.metadata["refined"]["budget"] == 64
    # the input skill is untouched
    assert np.array_equal(get_coordinates(skill, c), res.start)


@pytest.mark.parametrize("budget,population", [(30, 8), (8, 8), (17, 4)])
def test_the_budget_is_respected(budget, population):
    skill = _skill()
    c = search_coordinates(skill)
    calls = []
    res = refine(skill, c, lambda s: calls.append(1) or 0.0, seed=0, budget=budget,
                 population=population)
    assert len(calls) == res.evaluations == (budget // population) * population <= budget
    assert len(res.history) == budget // population
    batches = []
    res = refine(skill, c, lambda ss: batches.append(len(ss)) or [0.0] * len(ss), seed=0,
                 budget=budget, population=population, batched=True)
    assert batches == [population] * (budget // population)
    with pytest.raises(ValueError, match="less than one generation"):
        refine(skill, c, lambda s: 0.0, seed=0, budget=population - 1, population=population)


def test_same_seed_same_result_whatever_else_draws_random_numbers():
    skill = _skill()
    c = search_coordinates(skill)
    target = get_coordinates(skill, c) + 0.5

    def noisy(s):  # consumes the global numpy state between candidates
        return -float(np.sum((get_coordinates(s, c) - target) ** 2)) + np.random.rand() * 0  # noqa: NPY002

    np.random.seed(1)  # noqa: NPY002 (the global state on purpose)
    a = refine(skill, c, noisy, seed=7, budget=40)
    np.random.seed(99)  # noqa: NPY002
    b = refine(skill, c, noisy, seed=7, budget=40)
    other = refine(skill, c, noisy, seed=8, budget=40)
    assert np.array_equal(a.final, b.final)
    assert [g.rewards for g in a.history] == [g.rewards for g in b.history]
    assert not np.array_equal(a.final, other.final)


def _mean_shift(reward_for, seeds, budget=32, population=8):
    """(seeds, N) displacements of the final mean from the start, in the search's units."""
    skill = _skill()
    c = search_coordinates(skill)
    start = get_coordinates(skill, c)
    return np.stack([refine(skill, c, reward_for(seed, c), seed=seed, budget=budget,
                            population=population).final - start for seed in seeds])


def test_a_reward_that_ignores_the_weights_leaves_them_statistically_unchanged():
    seeds = range(40)

    def coin(seed, c):  # success 0/1 at random, whatever the weights
        rng = np.random.default_rng(1000 + seed)
        return lambda s: float(rng.random() < 0.5)

    shift = _mean_shift(coin, seeds)
    z = shift.mean(0) / (shift.std(0, ddof=1) / np.sqrt(len(shift)))
    assert np.all(np.abs(z) < 4.0), z  # per coordinate, no drift beyond chance
    # control: a reward that rewards coordinate 0 drifts it (the check above can fail)
    shift = _mean_shift(lambda seed, c: (lambda s: float(get_coordinates(s, c)[0])), seeds)
    z0 = shift[:, 0].mean() / (shift[:, 0].std(ddof=1) / np.sqrt(len(shift)))
    assert z0 > 4.0


def test_a_constant_reward_reports_no_improvement():
    skill = _skill()
    res = refine(skill, search_coordinates(skill), lambda s: 0.25, seed=0, budget=24)
    rows = [g.as_dict() for g in res.history]
    assert all(r["mean_reward"] == r["best_reward"] == 0.25 for r in rows)


def test_goal_step_scales_move_each_goal_by_step_at_the_demos_features():
    skill = _skill()
    c = search_coordinates(skill)
    rng = np.random.default_rng(0)
    phi = rng.normal(0.2, 0.1, size=(M, 15))
    step = 0.01
    s = goal_step_scales(skill, c, phi, step)
    # closed form: E_z mean_demos (Σ_i z_i s_i φ_i)² = Σ_i s_i² mean(φ_i²) = step² per component
    for d in range(3):
        rows = c[:, 1] == d
        ms = [1.0 if m == BIAS else np.mean(phi[m] ** 2) for m in c[rows, 0]]
        assert np.isclose(np.sum(s[rows] ** 2 * np.array(ms)), step ** 2)
    # and by sampling: goal displacements of candidates drawn at sigma 1 in the scaled space
    z = rng.standard_normal((4000, len(c)))
    goals = []
    for zz in z[:400]:
        moved = with_coordinates(skill, c, get_coordinates(skill, c) + s * zz)
        goals.append((moved(torch.as_tensor(phi.T)) - skill(torch.as_tensor(phi.T))).numpy())
    rms = np.sqrt(np.mean(np.stack(goals) ** 2, axis=(0, 1)))
    assert np.allclose(rms, step, rtol=0.15), rms
    with pytest.raises(ValueError, match="basis 0"):
        goal_step_scales(skill, search_coordinates(skill, basis=(1,)), phi)


def test_bad_rewards_and_settings_raise():
    skill = _skill()
    c = search_coordinates(skill)
    with pytest.raises(ValueError, match="NaN"):
        refine(skill, c, lambda s: float("nan"), seed=0, budget=8)
    with pytest.raises(ValueError, match="expected 8 values"):
        refine(skill, c, lambda ss: [0.0], seed=0, budget=8, batched=True)
    with pytest.raises(ValueError, match="scales"):
        refine(skill, c, lambda s: 0.0, seed=0, budget=8, scales=np.zeros(len(c)))
    with pytest.raises(ValueError, match="seed"):
        refine(skill, c, lambda s: 0.0, seed=-1, budget=8)

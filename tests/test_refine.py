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


# -- the refinement experiment's reward, seeds and run --------------------------------------


def test_distance_terms_and_reward_closed_form():
    from skillprior.experiments.refinement import distance_terms, execution_reward

    details = {"gap": 0.02, "tilt_deg": 20.0, "inside": 1.0, "collisions": 2.0, "same": 0.3}
    reference = {"gap": 0.01, "tilt_deg": 10.0, "inside": 0.0, "same": 0.3, "only_ref": 5.0}
    terms = distance_terms(details, reference)
    assert terms == pytest.approx({"gap": 0.5, "tilt_deg": 0.5, "inside": 1 / 1.01,
                                   "same": 0.0})
    assert execution_reward(True, details, reference) == pytest.approx(
        1 - (0.5 + 0.5 + 1 / 1.01) / 4)
    assert execution_reward(True, reference, reference) == 1.0
    assert distance_terms({"edge": float("inf")}, {"edge": 0.002}) == {"edge": 1.0}
    # a failure further from the teacher's numbers scores lower, and never below -1
    near = execution_reward(False, {"gap": 0.012}, {"gap": 0.01})
    far = execution_reward(False, {"gap": 0.2}, {"gap": 0.01})
    assert -1.0 < far < near < 0.0
    assert execution_reward(False, {}, {}) == 0.0


def test_search_scenes_are_neither_demos_nor_evaluation_scenes():
    from skillprior.experiments.execution import execution_seed
    from skillprior.experiments.refinement import search_seed
    from skillprior.sim.generate import demo_seed

    search = {search_seed(0, "push", i, g, k) for i in range(2) for g in range(5)
              for k in range(2)}
    assert len(search) == 20
    assert not search & {execution_seed(0, "push", i) for i in range(50)}
    assert not search & {demo_seed(0, "push", k, i) for k in range(3) for i in range(15)}
    assert search_seed(1, "push", 0, 0, 0) != search_seed(0, "push", 0, 0, 0)


def test_refinement_config_refuses_bad_settings():
    from skillprior.experiments.refinement import RefinementConfig

    assert RefinementConfig().budget == 32
    with pytest.raises(ValueError, match="population"):
        RefinementConfig(population=1)
    with pytest.raises(ValueError, match="coordinates"):
        RefinementConfig(coordinates="all")
    with pytest.raises(ValueError, match="step"):
        RefinementConfig(step=0.0)


def test_in_a_real_scene_the_reward_ranks_the_rule_above_a_displaced_goal():
    """The reward can come out badly: the task's rule succeeds and scores near 1, the same rule
    with its goal 5 cm off along x fails and scores below 0 (place, a new SAPIEN scene)."""
    from skillprior.experiments.refinement import execution_reward, reference_details, search_seed
    from skillprior.sim.executor import ExecutionConfig, Executor
    from skillprior.skill_plan import SkillPlan, rule_skill

    ex = Executor("place", ExecutionConfig(clouds="mesh", png=False))
    scene = ex.prepare(search_seed(0, "place", 0, 0, 0), 0)
    reference = reference_details(ex, scene)["place"]
    assert reference  # the teacher's numbers exist
    rule = rule_skill(ex.task, "place")
    displaced = with_coordinates(rule, [[BIAS, 0, 0]], [float(rule.bias[0, 0]) + 0.05])
    out = {}
    for name, skill in (("rule", rule), ("displaced", displaced)):
        o = ex.execute(scene, {"place": SkillPlan(skill, 2.6)}).outcomes[0]
        out[name] = (o.success, execution_reward(o.success, o.details, reference))
    assert out["rule"][0] and out["rule"][1] > 0.5, out
    assert not out["displaced"][0] and out["displaced"][1] < 0.0, out


@pytest.fixture(scope="module")
def place_file(tmp_path_factory):
    from skillprior.sim.dataset import write_task
    from skillprior.sim.generate import generate_task

    d = tmp_path_factory.mktemp("refine_data")
    write_task(d / "place.h5", generate_task("place", seed=0, n_per_set=1, object_sets=[0, 1],
                                             progress=False))
    return d


def test_refinement_is_a_registered_experiment():
    from skillprior.experiments.refinement import run_from_config
    from skillprior.experiments.registry import get_experiment

    assert get_experiment("refinement") is run_from_config


@pytest.mark.slow  # renders two demos, trains and runs 4 executions (about 70 s here)
def test_app_refinement_last_line(place_file, tmp_path):
    """experiment=refinement end to end on one task (two rendered place demos, the
    ground-truth prior, 2 candidates × 1 generation, 1 held-out scene, mesh clouds)."""
    import json
    import subprocess
    import sys

    from skillprior.skill import load_skill

    run = tmp_path / "run"
    args = ["experiment=refinement", "task=place", f"data_dir={place_file}",
            "prior@priors.meta=ground_truth", "experiment.clouds=mesh",
            "experiment.refinement.population=2", "experiment.refinement.generations=1",
            "experiment.refinement.evaluations=1", "progress=false", f"hydra.run.dir={run}"]
    proc = subprocess.run([sys.executable, "-m", "skillprior.experiment", *args],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["experiment"] == "refinement" and out["executions"] == 2
    assert out["evaluation_executions"] == 2  # one scene, before and after
    assert out["physics_steps"] >= 0 and out["seconds_per_execution"] > 0
    for phase in ("before", "after"):
        assert set(out[phase]) == {"overall", "place"} and 0 <= out[phase]["place"] <= 1
    metrics = json.loads((run / "metrics.json").read_text())
    search = metrics["per_skill"]["place"]["search"]
    assert len(search["history"]) == 1 and len(search["history"][0]["rewards"]) == 2
    assert len(metrics["search_trials"]) == 2 and len(metrics["trials"]) == 2
    learned = load_skill(run / "skills" / "meta" / "place" / "skill.pt")
    refined = load_skill(run / "skills" / "refined" / "place" / "skill.pt")
    assert np.allclose(get_coordinates(refined, search_coordinates(learned)), search["final"])
    assert torch.equal(refined.selected, learned.selected)
    assert torch.equal(refined.bias[:, 1:], learned.bias[:, 1:])

"""skillprior.skill.policy_search: CMA-ES over a skill's selected weights, checked against closed
forms."""

import numpy as np
import pytest
import torch

from skillprior.skill import Skill
from skillprior.skill.policy_search import (
    BIAS,
    check_coordinates,
    coordinate_names,
    get_coordinates,
    goal_step_scales,
    refine,
    search_coordinates,
    with_coordinates,
)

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


def test_band_margins_and_reward_closed_form():
    from skillprior.experiments.refinement import SUCCESS_BONUS, band_margins, execution_reward

    # place: height band [-5, 15] mm, centre offset <= offset_limit, rests_on_target a flag
    details = {"height_above_top": 0.0, "centre_offset": 0.04, "offset_limit": 0.03,
               "rests_on_target": 1.0}
    m = band_margins("place", details)
    # inside 5 mm from the low edge -> 0.5; 1 cm beyond the limit -> -1/(1+1); flag +1;
    # no collisions reported -> +1
    assert m == pytest.approx({"height_above_top": 0.5, "centre_offset": -0.5,
                               "rests_on_target": 1.0, "collisions": 1.0})
    assert execution_reward("place", False, details) == pytest.approx(0.5)
    ok = {**details, "centre_offset": 0.0}  # 3 cm inside its band: capped at 1
    assert band_margins("place", ok)["centre_offset"] == 1.0
    assert execution_reward("place", True, ok) == pytest.approx(SUCCESS_BONUS + 3.5 / 4)
    # a collision, a flag that does not hold, an infinite number, angles in 10 degrees
    bad = band_margins("cut", {"edge_above_table": float("inf"), "over_cut_region": 0.0,
                               "collisions": 2.0})
    assert bad == {"edge_above_table": -1.0, "over_cut_region": -1.0, "collisions": -1.0}
    # a term the check names as failed without a band here still counts -1
    tilt = {"face_down_error_deg": 0.0, "lowest_above_table": 0.005, "edge_slide": 0.0}
    assert execution_reward("tilt", False, tilt) == pytest.approx(1.0)
    assert execution_reward("tilt", False, tilt, failed=("new_term",)) == pytest.approx(0.6)
    assert execution_reward("tilt", False, tilt, failed=("edge_slide",)) == pytest.approx(1.0)
    assert band_margins("tilt", {"face_down_error_deg": 35.0})["face_down_error_deg"] == \
        pytest.approx(-2 / 3)
    # wipe's travel band is relative: at least half the free length; fractions in tenths
    w = band_margins("wipe", {"travel": 0.09, "free_length": 0.2, "contact_fraction": 0.85})
    assert w["travel"] == pytest.approx(-0.5) and w["contact_fraction"] == pytest.approx(-1 / 3)
    # further off scores lower, never flat; every success outranks every failure
    far = [execution_reward("tilt", False, {"lowest_above_table": 0.015 + d})
           for d in (0.01, 0.03, 0.1, 1.0)]
    assert far == sorted(far, reverse=True) and len(set(far)) == 4 and far[-1] > -1
    worst_success = execution_reward("tilt", True, {"lowest_above_table": 0.015,
                                                    "face_down_error_deg": 15.0})
    best_failure = execution_reward("tilt", False, {"lowest_above_table": 0.005,
                                                    "face_down_error_deg": 0.0})
    assert worst_success > best_failure
    # push: moved_x within push_bound of push_nominal (term push_distance, two details), and
    # in its 2-20 cm range (term moved_x)
    push = band_margins("push", {"moved_x": 0.15, "push_nominal": 0.10, "push_bound": 0.04})
    assert push["push_distance"] == pytest.approx(-0.5) and push["moved_x"] == 1.0
    with pytest.raises(ValueError, match="no success bands"):
        band_margins("juggle", {})


def test_the_acceptance_rule():
    from skillprior.experiments.refinement import accept

    start = [(True, 2.5), (False, 0.2), (True, 2.1)]
    assert accept(start, start)  # not worse: kept
    assert accept(start, [(True, 2.6), (True, 2.2), (False, 0.3)])  # as many successes, more reward
    assert not accept(start, [(True, 2.9), (False, 0.9), (False, 0.9)])  # fewer successes
    assert not accept(start, [(True, 2.4), (False, 0.2), (True, 2.1)])  # less reward
    with pytest.raises(ValueError, match="same non-zero number"):
        accept(start, start[:2])


# -- a hand-built problem with a known optimum: the goal of a skill vs a rule ----------------

_W = np.array([[0.5, 0.0], [0.0, 0.0], [0.0, 0.8]])  # (D, M) the rule's goal weights
_B = np.array([0.02, -0.01, 0.05])  # the rule's goal constants (m)


def _toy_bands():
    from skillprior.experiments.refinement import Band

    return tuple(Band(f"error_{a}", -0.01, 0.01) for a in "xyz")  # a 1 cm band per axis


def _toy_skill(offset) -> Skill:
    """The rule's goal weights, its constants + ``offset`` (3,) m."""
    sel = torch.tensor([[True, False], [False, False], [False, True]])
    w = torch.zeros(2, 3, 5, dtype=torch.float64)
    w[:, :, 0] = torch.as_tensor(_W.T)
    b = torch.zeros(3, 5, dtype=torch.float64)
    b[:, 0] = torch.as_tensor(_B + np.asarray(offset))
    return Skill(["f0", "f1"], ["x", "y", "z"], w, b, sel)


def _toy_scene(*key):
    """A scene: its features (2,) and the execution's noise on the goal (3,), 4 mm."""
    rng = np.random.default_rng(list(key))
    return rng.uniform(0.05, 0.3, 2), rng.normal(0.0, 0.004, 3)


def _toy_outcome(skill, scene, sign=1.0):
    """(success, reward) in closed form: success iff the executed goal lies within 1 cm of the
    rule's on every axis; the reward is the experiment's, on those three numbers."""
    from skillprior.experiments.refinement import execution_reward

    phi, noise = scene
    error = skill.shape_parameters(torch.as_tensor(phi))[:, 0].numpy() - (_W @ phi + _B) + noise
    details = {f"error_{a}": float(e) for a, e in zip("xyz", error, strict=True)}
    ok = bool(np.all(np.abs(error) <= 0.01))
    return ok, sign * execution_reward("toy", ok, details, bands=_toy_bands())


def _toy_search(offset, seed, sign=1.0, validation=0):
    """The experiment's search and acceptance (default settings, bias coordinates) on the toy;
    returns the start's, the final mean's and the chosen skill's held-out success rates and z
    goal errors (m), and whether the mean was accepted."""
    from skillprior.experiments.refinement import RefinementConfig, search_and_accept

    cfg = RefinementConfig(validation=validation)
    start = _toy_skill(offset)
    c = search_coordinates(start)
    c = c[c[:, 0] < 0]
    demos = np.random.default_rng(99).uniform(0.05, 0.3, (2, 15))
    scales = goal_step_scales(start, c, demos, cfg.step)

    def trials(candidates, g, phase):
        if phase == "validation":  # fresh scenes, one per index
            return [[_toy_outcome(s, _toy_scene(3000 + seed, g), sign) for s in candidates]]
        return [[_toy_outcome(s, _toy_scene(1000 + seed, g, k), sign) for s in candidates]
                for k in range(cfg.scenes_per_generation)]

    found = search_and_accept(start, c, scales, trials, cfg, seed)
    held_out = [_toy_scene(5000, k) for k in range(200)]  # never a search scene
    out = {}
    for name, s in (("start", start), ("mean", found.result.skill), ("chosen", found.skill)):
        out[name] = (float(np.mean([_toy_outcome(s, h)[0] for h in held_out])),
                     abs(float(get_coordinates(s, c)[2] - _B[2])))
    assert found.result.evaluations == cfg.budget
    assert len(found.pairs["start"]) == (validation or cfg.generations
                                         * cfg.scenes_per_generation)
    return out, found.accepted


def test_on_a_known_optimum_the_search_moves_the_goal_toward_it_and_raises_success():
    """A skill whose z constant is 3 cm off the rule's fails every time; 32 executions move its
    goal toward the rule's and raise held-out success; the same search on the sign-flipped
    reward moves it away and never raises success (the gain comes from the reward)."""
    runs = [_toy_search([0.0, 0.0, 0.03], seed) for seed in range(10)]
    flipped = [_toy_search([0.0, 0.0, 0.03], seed, sign=-1.0) for seed in range(10)]
    start = np.array([r["start"] for r, _ in runs])
    chosen = np.array([r["chosen"] for r, _ in runs])
    assert np.all(start[:, 0] == 0.0) and np.allclose(start[:, 1], 0.03)
    assert chosen[:, 1].mean() < 0.025 and chosen[:, 0].mean() > 0.1, chosen.mean(0)
    assert np.all(chosen[:, 0] >= start[:, 0])
    f = np.array([r["chosen"] for r, _ in flipped])
    assert f[:, 1].mean() > 0.03 and np.all(f[:, 0] == 0.0), f.mean(0)


def test_at_the_optimum_the_acceptance_rule_keeps_what_the_search_would_lose():
    """A skill at the rule's goal succeeds ~98 % of the time; the search's final mean drifts on
    the noisy reward and loses success held out, the acceptance rule keeps the start unless
    the mean did as well on the search's scenes, so the chosen skill does not lose."""
    runs = [_toy_search([0.0, 0.0, 0.0], seed) for seed in range(10)]
    start = np.mean([r["start"][0] for r, _ in runs])
    mean = np.mean([r["mean"][0] for r, _ in runs])
    chosen = np.mean([r["chosen"][0] for r, _ in runs])
    assert start > 0.9
    assert mean < start - 0.05  # the drift the rule is for (the check can fail)
    assert chosen >= start - 0.02
    assert sum(a for _, a in runs) < len(runs)
    # on 8 fresh validation scenes instead of the search's own: most of the loss is kept too
    # (measured: 0.94 against the start's 0.96 and the unchecked mean's 0.85)
    runs = [_toy_search([0.0, 0.0, 0.0], seed, validation=8) for seed in range(10)]
    assert np.mean([r["chosen"][0] for r, _ in runs]) >= mean + 0.05


def test_search_scenes_are_neither_demos_nor_evaluation_scenes():
    from skillprior.experiments.execution import execution_seed
    from skillprior.experiments.refinement import search_seed
    from skillprior.sim.teach.generate import demo_seed

    search = {search_seed(0, "push", i, g, k) for i in range(2) for g in range(5)
              for k in range(2)}
    assert len(search) == 20
    assert not search & {execution_seed(0, "push", i) for i in range(50)}
    assert not search & {demo_seed(0, "push", k, i) for k in range(3) for i in range(15)}
    assert search_seed(1, "push", 0, 0, 0) != search_seed(0, "push", 0, 0, 0)
    from skillprior.experiments.refinement import validation_seed

    valid = {validation_seed(0, "push", i, k) for i in range(2) for k in range(8)}
    assert len(valid) == 16 and not valid & search
    assert not valid & {execution_seed(0, "push", i) for i in range(50)}


def test_refinement_config_refuses_bad_settings():
    from skillprior.experiments.refinement import RefinementConfig

    assert RefinementConfig().budget == 32 and RefinementConfig().coordinates == "bias"
    with pytest.raises(ValueError, match="population"):
        RefinementConfig(population=1)
    with pytest.raises(ValueError, match="coordinates"):
        RefinementConfig(coordinates="all")
    with pytest.raises(ValueError, match="step"):
        RefinementConfig(step=0.0)
    with pytest.raises(ValueError, match="validation"):
        RefinementConfig(validation=-1)
    assert RefinementConfig().scope == "task"
    with pytest.raises(ValueError, match="scope"):
        RefinementConfig(scope="world")


def test_in_a_real_scene_the_reward_ranks_the_rule_above_displaced_goals():
    """The reward can come out badly: the task's rule succeeds and scores above 2, the same rule
    with its goal d off along x fails and scores below 1, 2 d off lower still (place, a new
    SAPIEN scene in PhysX; d = 2 cm beyond the scene's centre-offset limit, half the can's top,
    so that the displaced cup is off the band whatever can the scene drew); every band of the
    check is in the executor's details."""
    from skillprior.experiments.refinement import (
        BANDS,
        band_margins,
        execution_reward,
        search_seed,
    )
    from skillprior.sim.execute.controls import rule_skill
    from skillprior.sim.execute.executor import ExecutionConfig, Executor
    from skillprior.skill.plan import SkillPlan

    ex = Executor("place", ExecutionConfig(clouds="mesh", png=False))
    scene = ex.prepare(search_seed(0, "place", 0, 0, 0), 0)
    rule = rule_skill(ex.task, "place")
    out = {}
    for k in (0, 1, 2):
        shift = 0.0 if k == 0 else k * (out[0][2]["offset_limit"] + 0.02)
        skill = with_coordinates(rule, [[BIAS, 0, 0]], [float(rule.bias[0, 0]) + shift])
        o = ex.execute(scene, {"place": SkillPlan(skill, 2.6)}).outcomes[0]
        out[k] = (o.success, execution_reward("place", o.success, o.details), o.details)
        if k == 0:
            assert {b.detail for b in BANDS["place"]} <= set(o.details), o.details
            assert min(band_margins("place", o.details).values()) >= 0.0, o.details
    assert out[0][0] and out[0][1] > 2.0, out
    assert not out[1][0] and out[1][1] < 1.0, out
    assert out[2][1] < out[1][1], out


def test_refinement_is_a_registered_experiment():
    from skillprior.experiments.refinement import run_from_config
    from skillprior.experiments.registry import get_experiment

    assert get_experiment("refinement") is run_from_config


# renders two demos, trains, executes in PhysX: ~14 s alone on 2 cores (44 and 62 s measured at
# load 7-8, scaled by two reference tests run beside it, 5.8 + 4.5 s quiet)
@pytest.mark.slow
def test_app_refinement_last_line(rendered_task, tmp_path):
    """experiment=refinement end to end on one task (two rendered place demos, the
    ground-truth prior, 2 candidates × 1 generation, 1 held-out scene, mesh clouds)."""
    import json

    from app_in_process import run_app

    import skillprior.apps.experiment
    from skillprior.skill import load_skill

    run = tmp_path / "run"
    # the demos' perception is not read (oracle parts, mesh clouds at execution)
    data_dir = rendered_task("place", seed=0, n_per_set=1, object_sets=[0, 1]).parent
    args = ["experiment=refinement", "task=place", f"data_dir={data_dir}",
            "prior@priors.meta=ground_truth", "experiment.clouds=mesh",
            "experiment.refinement.population=2", "experiment.refinement.generations=1",
            "experiment.refinement.evaluations=1", "progress=false", f"hydra.run.dir={run}"]
    out = run_app(skillprior.apps.experiment.main, *args).last_json()  # in this process
    # 2 candidates x 1 generation, then the start and the final mean in that scene
    assert out["experiment"] == "refinement" and out["executions"] == 4
    accepted = out["accepted"]["place"]
    # one scene, before and after (and the unchecked mean where it was refused)
    assert out["evaluation_executions"] == (2 if accepted else 3)
    assert out["physics_steps"] > 0 and out["seconds_per_execution"] > 0  # PhysX, the default
    for phase in ("before", "after"):
        assert set(out[phase]) == {"overall", "place"} and 0 <= out[phase]["place"] <= 1
    metrics = json.loads((run / "metrics.json").read_text())
    search = metrics["per_skill"]["place"]["search"]
    assert len(search["history"]) == 1 and len(search["history"][0]["rewards"]) == 2
    assert search["acceptance"]["start"]["scenes"] == 1
    assert len(metrics["search_trials"]) == 4 and len(metrics["trials"]) == (2 if accepted else 3)
    learned = load_skill(run / "skills" / "meta" / "place" / "skill.pt")
    refined = load_skill(run / "skills" / "refined" / "place" / "skill.pt")
    coords = search_coordinates(learned)
    coords = coords[coords[:, 0] == BIAS]  # the default: the goal's constants
    assert np.allclose(get_coordinates(refined, coords),
                       search["final"] if accepted else search["start"])
    assert torch.equal(refined.selected, learned.selected)
    assert torch.equal(refined.bias[:, 1:], learned.bias[:, 1:])

"""The experiments' logic on fake task files (skillprior.experiments), without Hydra apps."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from skillprior.data import read_task
from skillprior.data.skill_data import SkillData
from skillprior.experiments.curriculum import run_curriculum
from skillprior.experiments.feature_selection import run_feature_selection
from skillprior.experiments.goal_prediction import run_goal_prediction
from skillprior.learn import batch as batch_module
from skillprior.learn.batch import SSVSBatch, ssvs_kwargs
from skillprior.learn.priors import PoolCache, PriorSpec, clip_prob, relevant_fraction
from skillprior.learn.regression import regress
from skillprior.learn.scores import confusion, mean_std, power_shift, selection_scores
from skillprior.learn.task_skills import load_skills, other_task_skills, same_task
from skillprior.learn.world import world_structure
from skillprior.reports.results import aggregate, collect, readme_table
from skillprior.runs.folders import FAILURE_FILE, METRICS_FILE, finished_metrics, run_once
from skillprior.sim import fake

TINY = {"num_samples": 150, "warmup": 40, "num_chains": 2}


@pytest.fixture(scope="module")
def data_dir(fake_tasks) -> Path:
    return fake_tasks(n_per_set=5, seed=0)  # shared, read-only


@pytest.fixture(scope="module")
def skills(data_dir):
    return load_skills({t: data_dir / f"{t}.h5" for t in fake.TASK_NAMES})


# --------------------------------------------------------------------------------------------
# data


def test_fake_tasks_are_valid_task_files_with_the_nine_skills(data_dir, skills):
    data = read_task(data_dir / "cut.h5")
    assert data.skills == ["cut_prep", "cut"] and len(data.demos) == 15
    assert list(skills) == [s for t in fake.TASK_NAMES for s in fake.TASK_SKILLS[t]]
    sd = skills["place"]
    assert sd.phi.shape == (30, 15) and sd.meta.shape == (3, 15, 30, 8)
    assert sd.w_target.shape == (3, 15, 5) and sd.labels.shape == (3, 30)
    # the labels are the rule's features; w̃_0 is the demonstrated goal offset
    assert sd.relevant()["x"] == ["pos_o2_p2_x"]  # p1 is o2 as a whole, p2 its top
    np.testing.assert_allclose(sd.w_target[:, :, 0].T, sd.goal - sd.start, atol=1e-12)
    # the rule (plus the teacher's few mm) is what the hand did
    x = sd.feature_names.index("pos_o2_p2_x")
    assert np.abs(sd.w_target[0, :, 0] - sd.phi[x]).max() < 0.015


def test_leave_task_out_pool_excludes_the_skills_own_task(skills):
    cache = PoolCache(skills)
    for target in ("push", "push_prep", "place"):
        pool, names = cache.pool(target)
        assert set(same_task(skills, target)).isdisjoint(names)
        assert names == other_task_skills(skills, target)
        origins = {names[i] for i in np.unique(pool.origin[:, 0])}
        assert origins == set(names)  # every row comes from another task's skill
        assert not {skills[n].task for n in origins} & {skills[target].task}
        assert len(pool.labels) == sum(3 * skills[n].n_demos * skills[n].n_features
                                       for n in names)
    # the uniform prior's c is the relevant fraction of those skills
    c = cache.uniform_c("push")
    want = np.mean(np.concatenate([skills[n].labels.ravel()
                                   for n in other_task_skills(skills, "push")]))
    assert c == pytest.approx(want)


# --------------------------------------------------------------------------------------------
# metrics


def test_selection_scores_on_hand_made_selections():
    truth = np.zeros((3, 10), bool)
    truth[0, 0] = truth[1, 1] = truth[2, 2] = truth[2, 3] = True  # 4 relevant of 30
    sel = np.zeros_like(truth)
    sel[0, 0] = sel[2, 2] = True  # 2 hits
    sel[1, 5] = True  # 1 false positive
    s = selection_scores(sel, truth)
    assert (s["tp"], s["fp"], s["fn"], s["tn"]) == (2, 1, 2, 25)
    assert s["precision"] == pytest.approx(2 / 3)
    assert s["recall"] == pytest.approx(2 / 4)
    assert s["accuracy"] == pytest.approx(27 / 30)
    assert s["accuracy_none"] == pytest.approx(26 / 30)  # selecting nothing: the 26 irrelevant
    # perfect, and everything selected
    assert selection_scores(truth, truth)["precision"] == 1.0
    every = selection_scores(np.ones_like(truth), truth)
    assert every["recall"] == 1.0 and every["precision"] == pytest.approx(4 / 30)
    # nothing selected: precision is 0 by convention (zero_division), recall 0, accuracy high
    none = selection_scores(np.zeros_like(truth), truth)
    assert none["precision"] == 0.0 and none["recall"] == 0.0 and none["n_selected"] == 0
    assert none["accuracy"] == pytest.approx(26 / 30) == none["accuracy_none"]
    assert every["accuracy_none"] == pytest.approx(26 / 30)  # the baseline ignores the selection
    undefined = selection_scores(np.zeros_like(truth), truth, zero_division=float("nan"))
    assert math.isnan(undefined["precision"])
    # nothing relevant: recall falls back to zero_division as well
    assert selection_scores(sel, np.zeros_like(truth))["recall"] == 0.0
    # means skip undefined values and count the defined ones
    assert mean_std([0.5, float("nan"), 1.0]) == {"mean": 0.75, "std": 0.25, "median": 0.75,
                                                 "n": 2}
    with pytest.raises(ValueError, match="shape"):
        confusion(sel, truth[:2])


def test_power_shift_on_a_hand_built_case():
    truth = np.zeros((3, 4), bool)
    truth[0, 1] = truth[2, 3] = True  # 2 relevant pairs, 10 irrelevant
    prior = np.full((3, 4), 0.1)
    prior[2, 3] = 0.4
    post = np.zeros((3, 4))
    post[0, 1], post[2, 3] = 0.5, 0.2  # shifts +0.4 and −0.2: mean +0.1
    post[1, 0] = 0.3  # +0.2 on one irrelevant pair, −0.1 on the other nine: mean −0.07
    out = power_shift(post, prior, truth)
    assert out["relevant_minus_prior"] == pytest.approx(0.1)
    assert out["irrelevant_minus_prior"] == pytest.approx((0.2 - 0.9) / 10)
    # posterior = prior: no shift; nothing relevant: undefined
    assert power_shift(prior, prior, truth) == {"relevant_minus_prior": 0.0,
                                                "irrelevant_minus_prior": 0.0}
    assert math.isnan(power_shift(post, prior, np.zeros_like(truth))["relevant_minus_prior"])
    with pytest.raises(ValueError, match="one shape"):
        power_shift(post[:2], prior, truth)


def _skill(task: str, m: int, n_relevant: int) -> SkillData:
    labels = np.zeros((3, m), bool)
    labels.flat[:n_relevant] = True
    z = np.zeros((4, 3))
    return SkillData(task=task, skill=f"{task}{m}{n_relevant}",
                     feature_names=tuple(f"f{j}" for j in range(m)), phi=np.zeros((m, 4)),
                     meta=np.zeros((3, 4, m, 8)), labels=labels, w_target=np.zeros((3, 4, 5)),
                     start=z, goal=z, duration=np.ones(4))


def test_world_structure_on_hand_built_skills():
    skills = {s.skill: s for s in (_skill("a", 24, 3), _skill("a", 24, 6), _skill("b", 36, 9))}
    w = world_structure(skills, list(skills))
    # parts: task a 24 / 6 = 4, task b 36 / 6 = 6, averaged over the TASKS (not the skills)
    assert w["parts_per_scene"] == pytest.approx(5.0)
    assert w["features_per_component"] == pytest.approx((24 + 24 + 36) / 3)
    assert w["relevant_fraction"] == pytest.approx((3 + 6 + 9) / (3 * (24 + 24 + 36)))
    assert w["per_task"]["a"] == {"parts_per_scene": 4.0, "features_per_component": 24.0,
                                  "relevant_fraction": pytest.approx(9 / 144)}
    assert w["n_skills"] == 3
    with pytest.raises(ValueError, match="no skills"):
        world_structure(skills, [])


def test_ssvs_settings_pass_whatever_select_features_accepts(monkeypatch):
    cfg = {"num_samples": 10.0, "warmup": 2, "kernel": "paper", "min_feature_std": 0.01,
           "bogus": 1, "seed": 5, "progress": True, "a": None}
    # ints made ints; unknown keys, the experiments' own (seed, progress) and nulls dropped
    assert ssvs_kwargs(cfg) == {"num_samples": 10, "warmup": 2, "kernel": "paper",
                                "min_feature_std": 0.01}

    def select_features(phi, w_target, prior, *, num_samples=1000, scaling="unit", seed=0,
                        progress=False):
        """A future select_features with a scaling option."""

    monkeypatch.setattr(batch_module, "select_features", select_features)
    assert ssvs_kwargs({**cfg, "scaling": "physical"}) == {"num_samples": 10,
                                                           "scaling": "physical"}


# --------------------------------------------------------------------------------------------
# the batch and the regression


def test_ssvs_batch_pads_problems_of_different_sizes():
    rng = np.random.default_rng(1)
    batch = SSVSBatch()
    for m in (6, 11):
        phi = rng.normal(size=(m, 6))
        # feature 0 moves every column of W̃ one-for-one: selected under any scaling (with
        # the default physical scaling a feature that moves only some columns from 6 demos
        # can end below its prior, issue 9)
        w = np.outer(phi[0], np.ones(5)) + 0.01 * rng.normal(size=(6, 5))
        batch.add(phi, w, np.full(m, 0.3))
    batch.run(seed=0, **TINY)
    assert batch.result.selected.shape == (2, 11)
    assert not batch.result.selected[0, 6:].any()  # padding is never selected
    for i, m in enumerate((6, 11)):
        assert batch.selected(i).shape == (m,) and batch.selected(i)[0]
        w, b = batch.coefficients(i)
        assert w.shape == (m, 5) and b.shape == (5,)


def test_regress_fits_the_selected_features_exactly():
    rng = np.random.default_rng(2)
    phi = rng.normal(size=(8, 6))
    w = 0.3 + 2.0 * phi[3][:, None] * np.ones((1, 5))
    sel = np.zeros(8, bool)
    sel[3] = True
    weights, intercept = regress(phi, w, sel)
    np.testing.assert_allclose(weights[3], 2.0, atol=1e-10)
    np.testing.assert_allclose(intercept, 0.3, atol=1e-10)
    assert not weights[~sel].any()


def test_regress_leaves_out_near_constant_and_collinear_directions():
    rng = np.random.default_rng(3)
    phi = rng.normal(size=(3, 5)) * 0.05
    phi[1] = 0.2 + 1e-5 * rng.normal(size=5)  # a rigid grasp's 0.01 mm jitter
    phi[2] = phi[0] + 1e-6 * rng.normal(size=5)  # nearly a copy of feature 0
    w = (phi[0] + 0.001 * rng.normal(size=5))[:, None] * np.ones((1, 5))
    sel = np.ones(3, bool)
    test = np.array([0.05, 0.23, 0.05 + 0.02])  # the jitter and the copy differ in a new scene

    def predict(weights, intercept):
        return intercept[0] + test @ weights[:, 0]

    plain = predict(*regress(phi, w, sel))
    robust = predict(*regress(phi, w, sel, min_std=1e-3, rtol=1e-2))
    assert abs(plain - 0.05) > 1.0  # the plain fit extrapolates by metres
    assert abs(robust - 0.06) < 0.02  # half of the copy's offset, no blow-up
    weights, _ = regress(phi, w, sel, min_std=1e-3)
    assert not weights[1].any()  # the near-constant feature is left out


# --------------------------------------------------------------------------------------------
# the experiments


def test_feature_selection_meta_prior_beats_uniform_in_recall(skills):
    res = run_feature_selection(skills, repetitions=2, seed=0, ssvs=TINY)
    meta, uniform = res["summary"]["meta"], res["summary"]["uniform"]
    for s in (meta, uniform):
        assert {"precision", "recall", "accuracy"} <= set(s)
        assert s["n_trials"] == 9 * 2
    assert meta["recall"] > uniform["recall"] + 0.4  # measured 0.97 against 0.41
    # (precision: not asserted; with the physical scaling (ssvs default since d75fba2) the
    # meta prior selects most of the fake rules' shared features and more, 18 % precision
    # against the uniform's 44 % at this budget, where the column scaling gave 27 % and 0 %)
    assert set(res["per_skill"]["meta"]) == set(skills)
    # one batched SSVS call: 9 skills × 3 components × 2 repetitions × 2 priors
    assert res["settings"]["n_problems"] == 9 * 3 * 2 * 2
    t = res["trials"][0]
    assert len(t["demos"]) == 5 and set(t["selected"]) == {"x", "y", "z"}
    json.dumps(res)  # JSON-ready
    # selecting nothing: 1 − the relevant fraction of the trials' skills (same for both priors)
    want = 1.0 - relevant_fraction([skills[s].labels for s in skills])
    assert meta["accuracy_none"] == pytest.approx(want) == uniform["accuracy_none"]
    # the world: every fake scene has the same parts (counted here by the features' names)
    world = res["summary"]["world"]
    names = skills["place"].feature_names
    n_parts = len({n.split("_", 1)[1].rsplit("_", 1)[0] for n in names})  # pos_o2_p1_x: o2_p1
    assert world["parts_per_scene"] == n_parts and world["features_per_component"] == len(names)
    assert world["relevant_fraction"] == pytest.approx(1.0 - want)
    # power: the mean over the trials of each trial's shift; the planted rules explain the
    # goals, so under the flat prior the data lifts the relevant features above the others
    for name, s in (("meta", meta), ("uniform", uniform)):
        rows = [t for t in res["trials"] if t["prior"] == name]
        for k in ("relevant_minus_prior", "irrelevant_minus_prior"):
            assert s["power"][k] == pytest.approx(np.mean([t[k] for t in rows]))
    assert uniform["power"]["relevant_minus_prior"] > uniform["power"]["irrelevant_minus_prior"]


def test_a_cell_does_not_depend_on_the_other_skills_in_the_run(skills):
    """Demos and meta-prior training sets are drawn per (seed, repetition, skill)."""
    both = run_feature_selection(skills, targets=["place", "pour"], repetitions=1,
                                 priors=["ground_truth"], seed=4)
    one = run_feature_selection(skills, targets=["pour"], repetitions=1,
                                priors=["ground_truth"], seed=4)
    assert [t["demos"] for t in both["trials"] if t["skill"] == "pour"] == \
        [t["demos"] for t in one["trials"]]


def test_goal_prediction_ranks_ground_truth_first(skills):
    # the app's regression (conf/experiment/goal_prediction.yaml): with the plain least squares
    # (the function's default) the meta prior's predictions here are off by 4.5e9 cm
    res = run_goal_prediction(skills, targets=["place", "pour", "cut_prep"], repetitions=3,
                              seed=0, ssvs=TINY, min_std=0.001, rtol=0.01)
    s = res["summary"]
    assert set(s) == {"ground_truth", "meta", "uniform", "all"}
    assert s["ground_truth"]["rmse_cm"] < 1.0  # measured 0.44 (meta 2.7, uniform 1.1, all 14)
    others = [s[p]["rmse_cm"] for p in ("meta", "uniform", "all")]
    assert s["ground_truth"]["rmse_cm"] < min(others)
    assert s["ground_truth"]["recall"] == 1.0 and s["all"]["recall"] == 1.0
    t = res["trials"][0]
    assert t["test_demo"] not in t["train_demos"] and len(t["train_demos"]) == 5


def test_curriculum_reports_scores_against_the_number_of_earlier_skills(skills):
    res = run_curriculum(skills, repetitions=2, seed=0, ssvs=TINY)
    curve = res["by_n_earlier"]["meta"]
    assert [p["n_earlier"] for p in curve] == list(range(9))
    assert {"precision", "recall", "accuracy"} <= set(curve[0])
    first = [t for t in res["trials"] if t["prior"] == "meta" and t["n_earlier"] == 0]
    assert all(t["fallback"] for t in first)  # nothing earlier: the uniform fallback
    # the teacher's first skill starts the pool of every skill of another task
    for r, order in enumerate(res["orders"]):
        later = [t for t in res["trials"] if t["prior"] == "meta" and t["repetition"] == r
                 and t["n_earlier"] >= 1]
        teacher = [t for t in later if order[0] in t["pool_skills"]]
        assert len(teacher) >= len(later) - 1 and not any(t["fallback"] for t in teacher)
    assert sorted(res["orders"][0]) == sorted(skills)
    for t in res["trials"]:  # the pool never holds the skill's own task
        assert all(skills[p].task != t["task"] for p in t["pool_skills"])
    with pytest.raises(ValueError, match="labels"):
        run_curriculum(skills, labels="nope")


def test_curriculum_pool_leaves_out_the_prep_skill_and_gives_the_uniform_prior_its_c(skills):
    order = ["push_prep", "push", "place", "pour"]
    res = run_curriculum(skills, order=order, shuffle=False, repetitions=1, seed=0, ssvs=TINY,
                         initial_c=0.2)
    rows = {(t["skill"], t["prior"]): t for t in res["trials"]}
    # push after push_prep: push_prep's labels must not feed push → empty pool, fallback
    assert rows["push", "meta"]["pool_skills"] == [] and rows["push", "meta"]["fallback"]
    assert rows["push", "uniform"]["uniform_c"] == 0.2  # initial_c while the pool is empty
    assert rows["place", "meta"]["pool_skills"] == ["push_prep", "push"]
    assert not rows["place", "meta"]["fallback"]
    # the uniform c of place: the pool's relevant fraction — push_prep by the teacher (ground
    # truth, n_teacher = 1), push by what the meta prior selected for it
    push_sel = np.zeros((3, skills["push"].n_features), bool)
    for i, c in enumerate("xyz"):
        for f in rows["push", "meta"]["selected"][c]:
            push_sel[i, skills["push"].feature_names.index(f)] = True
    want = clip_prob(relevant_fraction([skills["push_prep"].labels, push_sel]))
    assert rows["place", "uniform"]["uniform_c"] == pytest.approx(want)
    # an oracle teacher: the pool's ground-truth fraction
    gt = run_curriculum(skills, order=order, shuffle=False, repetitions=1, seed=0, ssvs=TINY,
                        labels="ground_truth")
    c = next(t["uniform_c"] for t in gt["trials"] if t["skill"] == "pour")
    assert c == pytest.approx(relevant_fraction([skills[s].labels for s in order[:3]]))


def test_prior_spec_checks_its_kind():
    assert PriorSpec.from_config({"kind": "uniform", "c": 0.2}).c == 0.2
    with pytest.raises(ValueError, match="kind"):
        PriorSpec("flat")


def test_prior_spec_refuses_unknown_keys_by_name():
    """A typo in a prior's settings (Python use, where Hydra's struct mode does not check) is
    named, not silently dropped; every shipped conf/prior/*.yaml still loads."""
    with pytest.raises(ValueError, match="calibraton"):
        PriorSpec.from_config({"kind": "meta", "calibraton": "base_rate"})
    with pytest.raises(ValueError, match="no 'kind'"):
        PriorSpec.from_config({"ridge": 0.1})
    conf = Path(__file__).resolve().parents[1] / "conf" / "prior"
    for f in sorted(conf.glob("*.yaml")):
        spec = PriorSpec.from_config(yaml.safe_load(f.read_text()))
        assert spec.kind == f.stem.removesuffix("_paper")  # meta_paper: the paper's meta prior


# --------------------------------------------------------------------------------------------
# runs: resume, failures, aggregation


def _result(value: float) -> dict:
    trials = [{"skill": s, "prior": p, "repetition": 0, "precision": value, "recall": value,
               "accuracy": value, "accuracy_none": 0.95 if s == "place" else 0.85,
               "relevant_minus_prior": value - 0.2, "irrelevant_minus_prior": -0.01}
              for s in ("place", "pour") for p in ("meta", "uniform")]
    return {"experiment": "feature_selection", "trials": trials,
            "summary": {"meta": {"precision": value, "recall": value, "accuracy": value}}}


def test_resume_skips_a_finished_run_and_redoes_a_corrupt_one(tmp_path):
    calls = []

    def compute():
        calls.append(1)
        return _result(0.5)

    cfg = {"seed": 0, "experiment": {"name": "feature_selection"}, "progress": True}
    m, skipped = run_once(tmp_path, cfg, compute, "feature_selection")
    assert not skipped and len(calls) == 1 and m["status"] == "complete"
    # same config (progress does not count) → skipped, nothing computed
    m2, skipped = run_once(tmp_path, {**cfg, "progress": False}, compute, "feature_selection")
    assert skipped and len(calls) == 1 and m2["summary"] == m["summary"]
    # another config → recomputed
    assert finished_metrics(tmp_path, {**cfg, "seed": 1})[0] is None
    # a truncated metrics.json → recomputed
    path = tmp_path / METRICS_FILE
    path.write_text(path.read_text()[:100])
    assert "not valid JSON" in finished_metrics(tmp_path, cfg)[1]
    _, skipped = run_once(tmp_path, cfg, compute, "feature_selection")
    assert not skipped and len(calls) == 2
    # a valid JSON that is not complete → recomputed
    data = json.loads(path.read_text())
    path.write_text(json.dumps({**data, "status": "running"}))
    _, skipped = run_once(tmp_path, cfg, compute, "feature_selection")
    assert not skipped and len(calls) == 3
    assert not list(tmp_path.glob(".*.tmp"))  # atomic writes leave nothing behind


def test_resume_needs_the_runs_artefacts(tmp_path):
    def compute():
        (tmp_path / "place").mkdir(exist_ok=True)
        (tmp_path / "place" / "skill.pt").write_bytes(b"x")
        return {**_result(0.5), "artefacts": ["place/skill.pt"]}

    run_once(tmp_path, {"seed": 0}, compute, "train")
    assert finished_metrics(tmp_path, {"seed": 0})[0] is not None
    (tmp_path / "place" / "skill.pt").unlink()
    assert "missing" in finished_metrics(tmp_path, {"seed": 0})[1]
    _, skipped = run_once(tmp_path, {"seed": 0}, compute, "train")
    assert not skipped and (tmp_path / "place" / "skill.pt").is_file()


def test_a_failed_run_writes_failure_json_and_reraises(tmp_path):
    def boom():
        raise RuntimeError("demo file broken")

    with pytest.raises(RuntimeError, match="broken"):
        run_once(tmp_path, {"seed": 0}, boom, "feature_selection")
    failure = json.loads((tmp_path / FAILURE_FILE).read_text())
    assert failure["status"] == "failed" and "demo file broken" in failure["error"]
    assert not (tmp_path / METRICS_FILE).exists()
    # a later successful run clears it
    run_once(tmp_path, {"seed": 0}, lambda: _result(0.1), "feature_selection")
    assert not (tmp_path / FAILURE_FILE).exists()


def _fake_sweep(root: Path, seeds: str, jobs: dict) -> Path:
    """A sweep dir as Hydra writes it: multirun.yaml, one run dir per started job."""
    root.mkdir(parents=True)
    (root / "multirun.yaml").write_text(yaml.safe_dump(
        {"hydra": {"overrides": {"task": [f"seed={seeds}", "experiment=feature_selection"]},
                   "sweeper": {"params": None}}}))
    for num, (seed, outcome) in enumerate(jobs.items()):
        run = root / str(num)
        (run / ".hydra").mkdir(parents=True)
        (run / ".hydra" / "overrides.yaml").write_text(
            yaml.safe_dump([f"seed={seed}", "experiment=feature_selection"]))
        cfg = {"seed": seed}
        if outcome == "ok":
            run_once(run, cfg, lambda seed=seed: _result(0.2 + 0.1 * seed),
                     "feature_selection")
        elif outcome == "fail":
            with pytest.raises(ValueError):
                run_once(run, cfg, lambda: (_ for _ in ()).throw(ValueError("bad")),
                         "feature_selection")
    return root


def test_aggregate_lists_missing_and_failed_runs_and_marks_the_result_partial(tmp_path):
    sweep = _fake_sweep(tmp_path / "sw", "0,1,2,3", {0: "ok", 1: "ok", 2: "fail"})
    status = {tuple(r.overrides): r.status for r in collect(sweep).runs}
    assert sorted(status.values()) == ["complete", "complete", "failed", "missing"]
    agg = aggregate(sweep, plots=False)
    assert agg["partial"]
    (group,) = agg["groups"].values()  # seeds are pooled: one group
    assert group["runs_expected"] == 4 and group["runs_complete"] == 2
    problems = {p["status"]: p for p in group["problems"]}
    assert "seed=3" in problems["missing"]["overrides"]
    assert "bad" in problems["failed"]["reason"]
    md = (sweep / "aggregate" / "results.md").read_text()
    assert "PARTIAL: 2 of 4 runs complete" in md
    lines = md.splitlines()
    assert any(ln.startswith("- missing: `") and "seed=3" in ln for ln in lines)
    assert any(ln.startswith("- failed: `") and "seed=2" in ln and "bad" in ln for ln in lines)
    # the means are over the complete runs only (seeds 0 and 1), and flagged partial
    row = next(r for r in agg["rows"] if r["prior"] == "meta" and r["value"] == "overall"
               and r["metric"] == "recall")
    assert row["mean"] == pytest.approx(0.25) and row["n"] == 4 and row["partial"]
    csv = (sweep / "aggregate" / "results.csv").read_text()
    assert "partial" in csv.splitlines()[0] and "True" in csv
    # complete sweep → not partial
    full = aggregate(_fake_sweep(tmp_path / "full", "0,1", {0: "ok", 1: "ok"}), plots=False)
    assert not full["partial"]


def test_aggregate_writes_charts_and_readme_table(tmp_path):
    sweep = _fake_sweep(tmp_path / "outputs" / "sw", "0,1", {0: "ok", 1: "ok"})
    agg = aggregate(sweep)
    pngs = sorted(Path(f).name for f in agg["files"] if f.endswith(".png"))
    assert pngs == ["fig_accuracy.png", "fig_precision.png", "fig_recall.png"]
    assert all((sweep / "aggregate" / p).read_bytes()[:4] == b"\x89PNG" for p in pngs)
    table = readme_table(tmp_path / "outputs")
    assert "| meta | 25.0 ± 5.0 | 48.9 |" in table  # ours beside the paper's precision
    assert "2 of 2 runs" in table
    # the accuracy of selecting nothing beside each accuracy: ours (0.95 and 0.85 over the
    # trials) beside the paper's 1 − 9.97 % relevant
    assert table.splitlines()[2].endswith("| 25.0 ± 5.0 | 89.2 | 90.0 ± 5.0 | 90.0 |")
    # the power (seeds 0, 1: value 0.2, 0.3 → relevant shift 0, +0.1)
    assert "meta +0.050 relevant, -0.010 irrelevant" in table
    md = (sweep / "aggregate" / "results.md").read_text()
    assert "| meta accuracy | uniform accuracy | meta accuracy_none | uniform accuracy_none |" \
        in md
    assert "| place | 25.0 ± 5.0 | 25.0 ± 5.0 | 25.0 ± 5.0 | 25.0 ± 5.0 | 25.0 ± 5.0 | " \
        "25.0 ± 5.0 | 95.0 ± 0.0 | 95.0 ± 0.0 | +0.050 ± 0.050 |" in md


def test_the_accuracy_chart_marks_the_accuracy_of_selecting_nothing(tmp_path):
    from skillprior.reports.results import _pooled_mean, bar_chart

    rows = [{"prior": p, "value": "s", "metric": m, "mean": v, "std": 0.01, "n": n}
            for p, n, acc, none in (("meta", 2, 0.85, 0.8), ("uniform", 6, 0.88, 0.9))
            for m, v in (("accuracy", acc), ("accuracy_none", none))]
    assert _pooled_mean(rows, "accuracy_none", ["meta", "uniform"], "s") == \
        pytest.approx((2 * 0.8 + 6 * 0.9) / 8)  # weighted by the trials
    args = (rows, "accuracy", ["meta", "uniform"], ["s"], "std", "accuracy")
    with_line = bar_chart(tmp_path / "a.png", *args, baseline="accuracy_none").read_bytes()
    without = bar_chart(tmp_path / "b.png", *args).read_bytes()
    assert with_line != without  # the dashed line is drawn
    assert "No goal_prediction results" in readme_table(tmp_path / "outputs", "goal_prediction")


def test_aggregate_execution_runs_per_skill_with_success_in_percent(tmp_path):
    run = tmp_path / "outputs" / "execution" / "run"
    outcomes = {"place": [1.0, 0.0, 1.0, 1.0], "tilt": [0.0, 0.0, 1.0, 0.0]}
    trials = [{"prior": "meta", "task": s, "skill": s, "execution": i, "repetition": i,
               "success": ok, "goal_error_cm": [1.0 + i, 0.0, 0.0], "goal_distance_cm": 1.0 + i}
              for s, oks in outcomes.items() for i, ok in enumerate(oks)]
    run_once(run, {"seed": 0}, lambda: {"summary": {"meta": {"success": {"overall": 0.5}}},
                                        "trials": trials}, "execution")
    agg = aggregate(run)
    rows = {(r["value"], r["metric"]): r for r in agg["rows"]}
    assert agg["unit"] == "skill"
    assert rows[("place", "success")]["mean"] == pytest.approx(0.75)
    assert rows[("overall", "success")]["mean"] == pytest.approx(0.5)
    assert rows[("overall", "goal_distance_cm")]["mean"] == pytest.approx(2.5)
    assert [Path(f).name for f in agg["files"] if f.endswith(".png")] == ["fig_execution.png"]
    md = (run / "aggregate" / "results.md").read_text()
    sem = np.std(outcomes["place"]) / 2  # the rows' std is numpy's (ddof 0)
    assert f"| place | 75.0 ± {100 * sem:.1f} |" in md  # percent, ± 1 s.e. over 4 executions
    table = readme_table(tmp_path / "outputs", "execution")
    sem = np.std(outcomes["place"] + outcomes["tilt"]) / np.sqrt(8)
    assert table.splitlines()[2].startswith(f"| meta | 50.0 ± {100 * sem:.1f} | 77.8 |")


def test_extracted_parts_hook_runs_on_a_small_fake_task():
    from skillprior.learn.task_skills import task_skills
    from skillprior.perception.part_sets import PerceptionWarning

    data = fake.fake_task("place", n_per_set=2, n_sets=1)
    with pytest.warns(PerceptionWarning, match="o3 never interacts .* in 2 of 2 demos"):
        sd = task_skills(data, parts="extracted")["place"]  # o3: the distractor
    assert sd.parts == "extracted" and sd.n_features > 0 and sd.labels.any()


def test_chosen_prior_replaces_the_experiments_priors():
    from skillprior.experiments.runner import chosen_prior

    config = {"experiment": {"name": "execution", "priors": ["meta"]},
              "priors": {"meta": {"kind": "meta", "ridge": 0.01}}}
    assert chosen_prior(config) is config  # no prior chosen: every prior of the experiment
    out = chosen_prior({**config, "prior": {"kind": "uniform", "c": None}})
    assert out["priors"] == {"uniform": {"kind": "uniform", "c": None}}
    assert out["experiment"]["priors"] is None and config["experiment"]["priors"] == ["meta"]
    with pytest.raises(ValueError, match="prior=all: the curriculum grows the meta prior"):
        chosen_prior({"experiment": {"name": "curriculum"}, "priors": {},
                      "prior": {"kind": "all"}})

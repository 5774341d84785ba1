"""Goal prediction with features the perception did not observe, and its extrapolation guard
(skillprior.experiments.goal_prediction: ``unobserved``, ``clip_range``;
skillprior.learn.task_skills: ``SkillData.observed``, ``SkillData.imputed``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from skillprior.data.skill_data import SkillData
from skillprior.experiments.goal_prediction import run_goal_prediction
from skillprior.learn.regression import regress
from skillprior.learn.task_skills import load_skills
from skillprior.sim import fake

TINY = {"num_samples": 150, "warmup": 40, "num_chains": 2}
FIXED = ("ground_truth", "all")  # no sampling: the regression and prediction alone


def _skill(phi: np.ndarray, observed: np.ndarray | None = None) -> SkillData:
    m, n = phi.shape
    z = np.zeros((n, 3))
    return SkillData(task="t", skill="s", feature_names=tuple(f"f{j}" for j in range(m)),
                     phi=phi, meta=np.zeros((3, n, m, 8)), labels=np.zeros((3, m), bool),
                     w_target=np.zeros((3, n, 5)), start=z, goal=z, duration=np.ones(n),
                     parts="extracted", observed=observed)


def test_imputed_puts_the_training_demos_observed_mean_in_every_unobserved_value():
    phi = np.array([[1.0, 2.0, 30.0, 4.0, 50.0],
                    [10.0, 20.0, 30.0, 40.0, 50.0],
                    [7.0, 8.0, 9.0, 10.0, 11.0]])
    obs = np.ones(phi.shape, bool)
    obs[0, 2] = obs[0, 4] = False  # f0 unseen in demos 2 and 4
    obs[2, [0, 1]] = False  # f2 unseen in demos 0 and 1
    sd = _skill(phi, obs)
    assert sd.n_unobserved == 4
    imp = sd.imputed([0, 1, 2])
    np.testing.assert_array_equal(imp.phi[0], [1.0, 2.0, 1.5, 4.0, 1.5])  # mean of demos 0, 1
    np.testing.assert_array_equal(imp.phi[1], phi[1])  # all observed: untouched
    np.testing.assert_array_equal(imp.phi[2], [9.0, 9.0, 9.0, 10.0, 11.0])  # only demo 2 seen
    # none of the training demos saw f2: 0 there and in the test demo, constant over training
    np.testing.assert_array_equal(sd.imputed([0, 1]).phi[2], [0.0, 0.0, 9.0, 10.0, 11.0])
    assert sd.phi[0, 2] == 30.0  # the original is left alone
    full = _skill(phi)
    assert full.imputed([0, 1]) is full and full.n_unobserved == 0
    with pytest.raises(ValueError, match="non-empty 1-D index into the 5 demos"):
        sd.imputed([0, 5])
    with pytest.raises(ValueError, match="non-empty 1-D index"):
        sd.imputed([])
    with pytest.raises(ValueError, match="observed: expected a bool array of phi's shape"):
        _skill(phi, obs[:, :4])
    with pytest.raises(ValueError, match="observed: expected a bool array"):
        _skill(phi, obs.astype(float))


@pytest.fixture(scope="module")
def skills(fake_tasks):
    d = fake_tasks(n_per_set=5, seed=0)
    return load_skills({t: d / f"{t}.h5" for t in fake.TASK_NAMES})


BAD = 3  # the place demo whose o2 top the "matching" fills in with the whole o2


def _with_whole_fill(skills) -> dict:
    """place's demo BAD as the part matching leaves it when the extraction found no top on o2:
    the top's six features are the whole object's, flagged unobserved."""
    sd = skills["place"]
    names = list(sd.feature_names)
    phi, obs = sd.phi.copy(), np.ones(sd.phi.shape, bool)
    for k in ("pos", "len"):
        for a in "xyz":
            j = names.index(f"{k}_o2_p2_{a}")
            phi[j, BAD] = sd.phi[names.index(f"{k}_o2_p1_{a}"), BAD]
            obs[j, BAD] = False
    assert np.abs(phi - sd.phi).max() > 0.01  # the whole's box differs from the top's
    return {**skills, "place": dataclasses.replace(sd, phi=phi, observed=obs)}


def test_imputation_changes_only_the_trials_that_touch_an_unobserved_value(skills):
    filled = _with_whole_fill(skills)
    runs = {u: run_goal_prediction(filled, targets=["place"], priors=FIXED, repetitions=12,
                                   seed=0, unobserved=u)
            for u in ("as_filled", "impute")}
    assert runs["as_filled"]["settings"]["unobserved"] == "as_filled"
    touched = 0
    for a, b in zip(runs["as_filled"]["trials"], runs["impute"]["trials"], strict=True):
        assert (a["test_demo"], a["train_demos"]) == (b["test_demo"], b["train_demos"])
        assert a["unobserved_test"] == b["unobserved_test"] == (6 if a["test_demo"] == BAD
                                                                 else 0)
        if a["test_demo"] != BAD and BAD not in a["train_demos"]:
            assert a["rmse_cm"] == b["rmse_cm"]  # nothing unobserved: bit for bit the same
        else:
            touched += 1
            assert a["rmse_cm"] != b["rmse_cm"]
    assert touched > 0
    # the default is the paper's: the filled values as they are
    default = run_goal_prediction(filled, targets=["place"], priors=FIXED, repetitions=12,
                                  seed=0)
    assert [t["rmse_cm"] for t in default["trials"]] == [
        t["rmse_cm"] for t in runs["as_filled"]["trials"]]
    with pytest.raises(ValueError, match="unobserved: expected one of"):
        run_goal_prediction(filled, targets=["place"], priors=FIXED, unobserved="drop")


def test_clip_range_bounds_the_test_features_by_the_training_demos(skills):
    """A test value 1 m outside the training demos: the unclipped prediction follows it, f = 0
    clips it to the training maximum and f = 1 to one range beyond; the predictions are the
    regression's at the clipped values."""
    sd = skills["place"]
    names = list(sd.feature_names)
    j = names.index("pos_o2_p2_x")  # the x rule's feature
    base = run_goal_prediction(skills, targets=["place"], priors=["ground_truth"],
                               repetitions=1, seed=0)
    t0 = base["trials"][0]
    test, train = t0["test_demo"], np.array(t0["train_demos"])
    phi = sd.phi.copy()
    phi[j, test] += 1.0
    far = {**skills, "place": dataclasses.replace(sd, phi=phi)}
    sel = sd.labels
    w, b = regress(np.broadcast_to(phi[:, train], (3, *phi[:, train].shape)),
                   sd.w_target[:, train], sel, 0.0, None)
    lo, hi = phi[:, train].min(axis=1), phi[:, train].max(axis=1)
    assert phi[j, test] > hi[j] + 0.5
    used = np.abs(w[:, :, 0]) > 0
    for f in (None, 0.0, 1.0):
        res = run_goal_prediction(far, targets=["place"], priors=["ground_truth"],
                                  repetitions=1, seed=0, clip_range=f)
        t = res["trials"][0]
        assert (t["test_demo"], t["train_demos"]) == (test, train.tolist())
        x = phi[:, test].copy()
        if f is not None:  # every feature to [min - f r, max + f r] of the training demos
            x = np.minimum(np.maximum(x, lo - f * (hi - lo)), hi + f * (hi - lo))
            assert x[j] == pytest.approx(hi[j] + f * (hi[j] - lo[j]), abs=1e-15)
        want = 100 * (sd.start[test] + b[:, 0] + x @ w[:, :, 0].T - sd.goal[test])
        np.testing.assert_allclose(t["error_cm"], want, rtol=1e-9, atol=1e-9)
        clipped = x != phi[:, test]
        assert t["clipped_used"] == int((used & clipped[None]).sum())
        assert (t["clipped_used"] >= 1) == (f is not None)
        assert res["settings"]["clip_range"] == f
    # a 1 m jump of the x feature moves the unclipped x prediction by ~1 m (weight ~1)
    assert abs(run_goal_prediction(far, targets=["place"], priors=["ground_truth"],
                                   repetitions=1, seed=0)["trials"][0]["error_cm"][0]) > 50
    for bad in (-1.0, float("nan"), True, "1"):
        with pytest.raises(ValueError, match="clip_range: expected None or a finite number"):
            run_goal_prediction(skills, targets=["place"], priors=FIXED, clip_range=bad)


def test_sampled_priors_see_the_imputed_features(skills):
    """The meta and uniform priors select from the same imputed Φ as the regression: with
    ``impute`` no trial's selection can name a feature whose training values were all
    unobserved (they are constant there)."""
    sd = skills["place"]
    names = list(sd.feature_names)
    obs = np.ones(sd.phi.shape, bool)
    j = names.index("pos_o2_p2_x")
    obs[j] = False  # never observed: constant 0 after imputation
    hidden = {**skills, "place": dataclasses.replace(sd, observed=obs)}
    res = run_goal_prediction(hidden, targets=["place"], priors=["uniform", "all"],
                              repetitions=3, seed=0, ssvs=TINY, unobserved="impute")
    for t in res["trials"]:
        assert all(names[j] not in t["selected"][c] for c in "xyz")
        assert t["unobserved_test"] == 1
    plain = run_goal_prediction(skills, targets=["place"], priors=["all"], repetitions=3,
                                seed=0)
    assert any(names[j] in t["selected"]["x"] for t in plain["trials"])

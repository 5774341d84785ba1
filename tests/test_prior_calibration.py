"""The meta prior's case-control calibration (``prior.calibration=base_rate``, not the paper's).

King & Zeng (2001, "Logistic regression in rare events data", eq. 7), Prentice & Pyke (1979):
a logistic regression fitted on a sample whose positive fraction ȳ differs from the population's
c estimates the slopes consistently but its intercept is off by logit(ȳ) − logit(c); the
correction adds log(c / (1 − c)) − log(ȳ / (1 − ȳ)) to every logit. Checked here: (a) the exact
identity against the closed form, (b) on a large pool drawn from a known logistic model, that the
correction recovers the true intercept and the pool's base rate (the uncorrected fit does not),
(c) that the paper's prior (no correction) is bit for bit the plain σ(ϕᵀθ), and that the
option reaches the prior from the configs: calibrated by default for users, the paper's in the
paper-reproduction experiments' ``meta`` row.
"""

from __future__ import annotations

import dataclasses
import io
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from skillprior.learn.priors import (
    PAPER_META,
    PoolCache,
    PriorSpec,
    fit_meta_prior,
    paper_specs,
    pool,
    prior_specs,
    skill_priors,
)
from skillprior.learn.streams import rng_for
from skillprior.prior import (
    CALIBRATIONS,
    N_META,
    PROB_EPS,
    MetaPrior,
    case_control_offset,
    irls_logistic,
    select_training_set,
)

F64 = torch.float64
ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"

# A known logistic model with a rare positive class: 7 standard-normal meta features and the bias.
TRUE_THETA = torch.tensor([1.0, -0.5, 0.8, 0.0, 0.3, -1.2, 0.5, -3.2], dtype=F64)


def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


def _pool(n: int, seed: int):
    """(x (n, 8) with the bias column, y (n,) bool) drawn from σ(xᵀ TRUE_THETA)."""
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(n, N_META, generator=g, dtype=F64)
    x[:, -1] = 1.0
    y = torch.rand(n, generator=g, dtype=F64) < torch.sigmoid(x @ TRUE_THETA)
    return x, y


# --------------------------------------------------------------------------------------------
# (a) the exact identity


def test_offset_is_the_closed_form():
    assert case_control_offset(0.1, 0.5) == pytest.approx(math.log(1 / 9), abs=1e-15)
    assert case_control_offset(0.2, 0.2) == 0.0
    assert case_control_offset(0.3, 0.6) == pytest.approx(
        math.log(0.3 / 0.7) - math.log(0.6 / 0.4), abs=1e-15)
    assert case_control_offset(0.9, 0.5) > 0 > case_control_offset(0.1, 0.5)


def test_corrected_logits_are_the_uncorrected_plus_the_offset():
    x, y = _pool(4000, seed=1)
    train = select_training_set(x, y, rng=3)
    c = float(y.double().mean())
    ybar = float(train.labels.mean())
    assert ybar == 0.5  # the paper's protocol: as many negatives as positives
    plain = MetaPrior().fit(train.meta_features, train.labels)
    fixed = MetaPrior().fit(train.meta_features, train.labels, population_rate=c)
    assert torch.equal(plain.theta, fixed.theta)  # the correction leaves the slopes alone
    offset = math.log(c / (1 - c)) - math.log(ybar / (1 - ybar))  # written out, not the helper
    assert float(fixed.offset) == pytest.approx(offset, abs=1e-14)
    assert float(plain.offset) == 0.0
    torch.testing.assert_close(fixed.logits(x), plain.logits(x) + offset, rtol=0, atol=1e-12)
    torch.testing.assert_close(fixed(x), torch.sigmoid(x @ plain.theta + offset).clamp(
        PROB_EPS, 1 - PROB_EPS), rtol=0, atol=1e-15)
    meta = x[:60].reshape(3, 4, 5, N_META)  # (components, demos, M, H)
    manual = torch.sigmoid(meta @ plain.theta + offset).mean(dim=-2)
    torch.testing.assert_close(fixed.skill_prior(meta), manual, rtol=0, atol=1e-15)


def test_unbalanced_training_set_uses_its_own_rate():
    """ȳ is the training set's fraction, whatever it is (here the whole pool: offset 0)."""
    x, y = _pool(3000, seed=2)
    c = float(y.double().mean())
    whole = MetaPrior().fit(x, y, population_rate=c)
    assert float(whole.offset) == 0.0
    half = x[:1000], y[:1000]
    ybar = float(half[1].double().mean())
    part = MetaPrior().fit(*half, population_rate=0.25)
    assert float(part.offset) == pytest.approx(_logit(0.25) - _logit(ybar), abs=1e-14)


def test_offset_survives_a_state_dict_and_an_old_state_loads_uncalibrated():
    x, y = _pool(2000, seed=4)
    train = select_training_set(x, y, rng=0)
    fixed = MetaPrior().fit(train.meta_features, train.labels, population_rate=0.1)
    buf = io.BytesIO()
    torch.save(fixed.state_dict(), buf)
    buf.seek(0)
    restored = MetaPrior()
    restored.load_state_dict(torch.load(buf))
    assert torch.equal(restored(x), fixed(x))
    old = {k: v for k, v in fixed.state_dict().items() if k != "offset"}  # saved before it
    legacy = MetaPrior()
    legacy.load_state_dict(old)
    assert float(legacy.offset) == 0.0
    assert torch.equal(legacy(x), MetaPrior(theta=fixed.theta)(x))


# --------------------------------------------------------------------------------------------
# (b) statistical: a large pool with a rare positive class


def test_correction_recovers_the_intercept_and_the_base_rate():
    """Tolerances fixed from the sampling error before running: the balanced sample has about
    n₊ = 10 000 positives and as many negatives, so the intercept's standard error is about
    √(1/n₊ + 1/n₋) ≈ 0.014 and the mean probability's about c · 0.014 ≈ 0.0015; the bounds (0.1
    on the intercept, 0.01 on the mean) are ~7 standard errors. The uncorrected fit is off by
    logit(½) − logit(c) ≈ 2.2 in the intercept."""
    x, y = _pool(200_000, seed=5)
    c = float(y.double().mean())
    assert 0.07 < c < 0.13  # the pool is what the test means by rare
    train = select_training_set(x, y, rng=11)
    plain = MetaPrior().fit(train.meta_features, train.labels)
    fixed = MetaPrior().fit(train.meta_features, train.labels, population_rate=c)
    true_b = float(TRUE_THETA[-1])
    assert abs(float(fixed.theta[-1] + fixed.offset) - true_b) < 0.1
    assert abs(float(plain.theta[-1]) - true_b) > 1.5
    torch.testing.assert_close(fixed.theta[:-1], TRUE_THETA[:-1], rtol=0, atol=0.1)
    assert abs(float(fixed(x).mean()) - c) < 0.01
    assert float(plain(x).mean()) - c > 0.15
    # the corrected probabilities are calibrated in the bins too, not just on average
    p = fixed(x)
    for lo, hi in ((0.0, 0.05), (0.05, 0.2), (0.2, 0.5), (0.5, 1.0)):
        m = (p >= lo) & (p < hi)
        assert abs(float(y[m].double().mean() - p[m].mean())) < 0.03, (lo, hi)


# --------------------------------------------------------------------------------------------
# (c) the default is the paper's, bit for bit


def test_default_is_the_plain_fit_bit_for_bit():
    x, y = _pool(3000, seed=6)
    train = select_training_set(x, y, rng=2)
    prior = MetaPrior().fit(train.meta_features, train.labels)
    ref = irls_logistic(train.meta_features, train.labels, 1e-2, max_iter=100, tol=1e-8)
    assert torch.equal(prior.theta, ref.theta)
    assert torch.equal(prior(x), torch.sigmoid(x @ ref.theta).clamp(PROB_EPS, 1 - PROB_EPS))
    meta = x[:90].reshape(3, 5, 6, N_META)
    assert torch.equal(prior.skill_prior(meta), torch.sigmoid(meta @ ref.theta).clamp(
        PROB_EPS, 1 - PROB_EPS).mean(dim=-2))


# --------------------------------------------------------------------------------------------
# Through learn.priors and the configs


@pytest.fixture(scope="module")
def skills(tmp_path_factory):
    from skillprior.learn.task_skills import load_skills
    from skillprior.sim.fake import write_fake_tasks

    return load_skills(write_fake_tasks(tmp_path_factory.mktemp("data"), n_per_set=2))


def test_fit_meta_prior_corrects_to_the_pools_fraction(skills):
    names = [s for s, d in skills.items() if d.task != "pour"]
    p, _ = pool(skills, names)
    paper = fit_meta_prior(p, 7, PAPER_META)
    base = fit_meta_prior(p, 7, PriorSpec("meta", calibration="base_rate"))
    assert torch.equal(paper.theta, base.theta) and float(paper.offset) == 0.0
    c = float(np.mean(p.labels))
    assert 0 < c < 0.5
    assert float(base.offset) == pytest.approx(_logit(c), abs=1e-12)  # ȳ = ½: logit(ȳ) = 0
    whole = fit_meta_prior(p, 7, PriorSpec("meta", training_set="all", calibration="base_rate"))
    assert float(whole.offset) == 0.0  # fitted on the pool itself: nothing to correct


def test_skill_priors_paper_unchanged_and_calibrated_lower(skills):
    target = next(s for s, d in skills.items() if d.task == "pour")
    demos = np.arange(3)
    cache = PoolCache(skills)
    specs = {"meta": PAPER_META, "uniform": PriorSpec("uniform")}
    explicit = {"meta": PriorSpec("meta", calibration="none"), "uniform": PriorSpec("uniform")}
    a, _, _ = skill_priors(skills, target, demos, specs, rng_for(0, 0, 1), cache)
    b, _, _ = skill_priors(skills, target, demos, explicit, rng_for(0, 0, 1), cache)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    cal = {"meta": PriorSpec("meta", calibration="base_rate"), "uniform": PriorSpec("uniform")}
    c_, _, _ = skill_priors(skills, target, demos, cal, rng_for(0, 0, 1), cache)
    assert np.array_equal(c_["uniform"], a["uniform"])  # the same draws for the other prior
    assert (c_["meta"] < a["meta"]).all()


def _compose(app: str, overrides):
    from hydra import compose, initialize_config_dir

    from skillprior.experiments.runner import chosen_prior, job_config

    with warnings.catch_warnings(), initialize_config_dir(config_dir=str(CONF),
                                                          version_base="1.3"):
        warnings.simplefilter("ignore", UserWarning)
        cfg = compose(app, overrides=list(overrides))
    return chosen_prior(job_config(cfg)) if app == "experiment" else job_config(cfg)


def test_users_get_the_calibrated_prior_and_the_paper_experiments_both():
    """The rule (docs/decisions.md): the paper-reproduction experiments' ``meta`` row is the
    paper's prior, ``meta_calibrated`` beside it; everything a user runs on a new skill (train,
    the curriculum, ``PriorSpec("meta")``) defaults to the calibrated one."""
    assert CALIBRATIONS == ("none", "base_rate")
    assert PriorSpec("meta").calibration == "base_rate"
    assert PriorSpec.from_config({"kind": "meta"}).calibration == "base_rate"
    assert PriorSpec("uniform").calibration == "none"
    assert paper_specs(["meta", "uniform", "meta_calibrated"]) == {
        "meta": PAPER_META, "uniform": PriorSpec("uniform"),
        "meta_calibrated": PriorSpec("meta")}
    for experiment in ("feature_selection", "goal_prediction", "execution", "refinement"):
        paired = _compose("experiment", [f"experiment={experiment}"])
        specs = prior_specs(paired["priors"])
        assert specs["meta"] == PAPER_META, experiment
        assert specs["meta_calibrated"] == PriorSpec("meta"), experiment
    diagnosed = prior_specs(_compose("experiment", ["experiment=diagnose_meta"])["priors"])
    assert diagnosed == {"meta": PAPER_META, "uniform": PriorSpec("uniform")}
    curriculum = _compose("experiment", ["experiment=curriculum"])
    assert prior_specs(curriculum["priors"])["meta"].calibration == "base_rate"
    assert PriorSpec.from_config(_compose("train", [])["prior"]) == PriorSpec("meta")
    # prior=<name> in a paper experiment: the calibrated prior keeps its row name
    assert list(_compose("experiment", ["experiment=feature_selection", "prior=meta"])[
        "priors"]) == ["meta_calibrated"]
    paper = _compose("experiment", ["experiment=feature_selection", "prior=meta_paper"])
    assert prior_specs(paper["priors"]) == {"meta": PAPER_META}
    assert PriorSpec.from_config(_compose("train", ["prior=meta_paper"])["prior"]) == PAPER_META
    for name, overrides in (
            ("meta", ["experiment=feature_selection", "priors.meta.calibration=base_rate"]),
            ("meta", ["experiment=goal_prediction", "priors.meta.calibration=base_rate"]),
            ("meta_calibrated", ["experiment=feature_selection", "prior=meta_paper",
                                 "prior.calibration=base_rate"])):
        specs = prior_specs(_compose("experiment", overrides)["priors"])
        assert specs[name].calibration == "base_rate", overrides
    train = _compose("train", ["prior=meta", "prior.calibration=base_rate"])
    spec = PriorSpec.from_config(train["prior"])
    assert spec == dataclasses.replace(PriorSpec("meta"), calibration="base_rate")


def test_bad_calibration_names_the_key():
    with pytest.raises(ValueError, match=r"^calibration: expected one of \('none', 'base_rate'\)"
                                         r", got 'bogus'"):
        PriorSpec.from_config({"kind": "meta", "calibration": "bogus"})
    with pytest.raises(ValueError, match=r"^calibration: .*only the meta prior"):
        PriorSpec("uniform", calibration="base_rate")
    bogus = ["experiment=feature_selection", "prior=meta", "prior.calibration=bogus"]
    with pytest.raises(ValueError, match=r"^calibration: .*got 'bogus'"):
        _compose("experiment", bogus)  # any string composes; the chosen prior is checked
    bogus = _compose("experiment", ["experiment=feature_selection",
                                    "priors.meta.calibration=bogus"])
    with pytest.raises(ValueError, match=r"^calibration: .*got 'bogus'"):
        prior_specs(bogus["priors"])


@pytest.mark.parametrize("rate", [0.0, 1.0, -0.1, 1.5, float("nan"), True, "0.1", None])
def test_bad_population_rate_names_the_argument(rate):
    x, y = _pool(500, seed=9)
    if rate is None:  # None is the default: no correction
        assert float(MetaPrior().fit(x, y, population_rate=rate).offset) == 0.0
        return
    with pytest.raises(ValueError, match=r"^population_rate: expected a probability strictly "
                                         r"inside \(0, 1\)"):
        MetaPrior().fit(x, y, population_rate=rate)
    with pytest.raises(ValueError, match=r"^population_rate:"):
        case_control_offset(rate, 0.5)


@pytest.mark.parametrize("rate", [0.0, 1.0, float("inf")])
def test_bad_sample_rate_names_the_argument(rate):
    with pytest.raises(ValueError, match=r"^sample_rate: expected a probability"):
        case_control_offset(0.1, rate)


def test_the_calibrated_row_leaves_the_papers_rows_as_they_are(skills):
    """feature_selection with meta_calibrated beside the paper's priors: the paper's rows are
    those of a run without it (it runs in an SSVS batch of its own), and its rows are those of
    the calibrated prior run alone (the same splits, training sets and seed)."""
    from skillprior.experiments.feature_selection import run_feature_selection

    targets = [s for s, d in skills.items() if d.task in ("pour", "cut")]
    kw = {"targets": targets, "n_demos": 2, "repetitions": 2, "seed": 5,
          "ssvs": {"num_samples": 60, "warmup": 20}}
    paper = run_feature_selection(skills, priors=["meta", "uniform"], **kw)
    both = run_feature_selection(skills, priors=["meta", "uniform", "meta_calibrated"], **kw)
    alone = run_feature_selection(skills, priors={"meta": PriorSpec("meta")}, **kw)

    def rows(res, name):
        return [{k: v for k, v in t.items() if k != "prior"} for t in res["trials"]
                if t["prior"] == name]

    for name in ("meta", "uniform"):
        assert rows(both, name) == rows(paper, name), name
    assert rows(both, "meta_calibrated") == rows(alone, "meta")
    assert len(rows(both, "meta_calibrated")) == 2 * len(targets)
    assert both["summary"]["meta"] == paper["summary"]["meta"]

"""skillprior.experiments.diagnose_meta: its trials are the feature-selection benchmark's, its
groups partition the pairs, and its AUC agrees with scikit-learn's."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from hydra import compose as hydra_compose
from hydra import initialize_config_dir

from skillprior.experiments import diagnose_meta as diag
from skillprior.experiments.config_files import experiment_files
from skillprior.experiments.feature_selection import run_feature_selection
from skillprior.experiments.runner import job_config, run_experiment
from skillprior.learn.task_skills import load_skills
from skillprior.runs.folders import METRICS_FILE

CONF = Path(__file__).resolve().parents[1] / "conf"
SMALL = ["ssvs.num_samples=60", "ssvs.warmup=10", "ssvs.num_chains=1"]


def compose(data_dir: str, parts: str, overrides=()) -> dict:
    """``conf/experiment.yaml`` with ``experiment=diagnose_meta``, as plain containers."""
    with warnings.catch_warnings(), initialize_config_dir(config_dir=str(CONF),
                                                          version_base="1.3"):
        warnings.simplefilter("ignore", UserWarning)
        cfg = hydra_compose("experiment", overrides=["experiment=diagnose_meta",
                                                     f"data_dir={data_dir}", f"parts={parts}",
                                                     *overrides])
    return job_config(cfg)


def test_feature_groups_from_names():
    names = ["pos_o1_p1_x", "len_o1_p2_z", "pos_o2_p1_y", "pos_o2_p2_x", "len_o3_p1_y"]
    g = diag.feature_groups(names)
    assert g["role"].tolist() == ["held", "held", "other", "other", "distractor"]
    assert g["part"].tolist() == ["whole", "affordance", "whole", "affordance", "whole"]
    assert g["kind"].tolist() == ["pos", "len", "pos", "pos", "len"]
    assert g["axis"].tolist() == [0, 2, 1, 0, 1]
    with pytest.raises(ValueError, match="pos_o1_x"):
        diag.feature_groups(["pos_o1_x"])


def test_auc_matches_sklearn_with_ties():
    from sklearn.metrics import roc_auc_score

    rng = np.random.default_rng(3)
    y = rng.random(200) < 0.2
    s = np.round(rng.random(200) + 0.5 * y, 1)  # rounded: many ties
    assert diag.auc(s, y) == pytest.approx(roc_auc_score(y, s), abs=1e-12)
    assert diag.auc(s, np.zeros(200, bool)) is None
    # by hand: 3 of the 4 (positive, negative) pairs ranked right; a tie counts one half
    assert diag.auc([0.1, 0.4, 0.35, 0.8], [0, 0, 1, 1]) == 0.75
    assert diag.auc([0.5, 0.5, 0.9], [0, 1, 1]) == 0.75


@pytest.fixture(scope="module")
def run(tmp_path_factory, fake_tasks):
    data = fake_tasks(n_per_set=2)  # shared, read-only
    run_dir = tmp_path_factory.mktemp("diag")
    config = compose(str(data), "oracle", ["experiment.repetitions=2", "progress=false",
                                           *SMALL])
    result, _ = run_experiment(config, run_dir)
    return data, run_dir / METRICS_FILE, result


@pytest.fixture(scope="module")
def bench(run):
    """The benchmark itself on the same files, config, repetitions and seed: (skills, result)."""
    data, _, result = run
    config = compose(str(data), "oracle", SMALL)
    skills = load_skills(experiment_files(config)[0], parts="oracle")
    return skills, run_feature_selection(skills, targets=result["settings"]["targets"],
                                         priors=config["priors"], repetitions=2, seed=0,
                                         ssvs=config["ssvs"])


def test_selections_are_the_benchmarks(run, bench):
    _, out, result = run
    assert json.loads(out.read_text())["scores"] == result["scores"]
    skills, bench = bench
    for name, key in (("meta", "meta_ssvs"), ("uniform", "uniform_ssvs")):
        rows = [t for t in bench["trials"] if t["prior"] == name]
        for c in ("tp", "fp", "fn", "tn"):
            assert result["scores"][key][c] == sum(t[c] for t in rows), (name, c)
    total = 2 * sum(3 * skills[s].n_features for s in result["settings"]["targets"])
    assert sum(result["scores"]["meta_prior_alone"][c] for c in ("tp", "fp", "fn", "tn")) == total


def test_groups_partition_the_pairs_and_the_false_positives(run):
    _, _, result = run
    groups = result["groups"]["by_group"].values()
    alone, ssvs = result["scores"]["meta_prior_alone"], result["scores"]["meta_ssvs"]
    assert sum(g["pairs"] for g in groups) == sum(alone[c] for c in ("tp", "fp", "fn", "tn"))
    assert sum(g["prior_fp"] for g in groups) == alone["fp"]
    assert sum(g["ssvs_tp"] for g in groups) == ssvs["tp"]
    for attr in result["groups"]["by_attribute"].values():
        assert sum(g["ssvs_fp"] for g in attr.values()) == ssvs["fp"]


def test_base_rate_diagnostic_lowers_the_prior(run):
    """c < ½ in every pool: moving the logits by log(c/(1 − c)) < 0 selects fewer pairs."""
    _, _, result = run
    assert all(0 < c < 0.5 for c in result["pool_relevant_fraction"].values())
    base, alone = result["scores"]["diagnostic_base_rate_prior_alone"], \
        result["scores"]["meta_prior_alone"]
    assert base["tp"] + base["fp"] < alone["tp"] + alone["fp"]
    # the option's offset (prior.calibration=base_rate): logit(c) − logit(½), c the pool's rows'
    # fraction, which is the uniform c here (every fake skill has the same number of demos)
    for s, c in result["pool_relevant_fraction"].items():
        assert result["base_rate_offset"][s] == pytest.approx(np.log(c / (1 - c)), abs=1e-9)


def test_false_positive_causes_by_relevant_relative():
    names = ["pos_o1_p1_x", "pos_o1_p2_x", "len_o1_p2_x", "len_o1_p1_x", "pos_o3_p1_x"]
    label = np.array([False, True, False, False, False])
    rec = {"skill": np.array(["s"] * 5), "rep": np.zeros(5, int), "comp": np.zeros(5, int),
           "feature": np.array(names), "label": label}
    causes = diag.false_positive_causes(rec, np.ones(5, bool))
    assert causes == {"part_twin": 1, "kind_sibling": 1, "twin_sibling": 1, "none": 1}
    assert diag.false_positive_causes(rec, label)["none"] == 0


def test_trial_means_are_the_benchmarks_summary(run, bench):
    """The mean over trials of the SSVS scores is feature_selection's summary."""
    result, bench = run[2], bench[1]
    for name in ("meta", "uniform"):
        ours = result["scores"]["trial_means"][f"{name}_ssvs"]
        for m in ("precision", "recall", "accuracy"):
            assert ours[m] == pytest.approx(bench["summary"][name][m], abs=1e-12), (name, m)

"""The meta prior against the uniform prior on the simulated world's own rules.

The feature-selection tests in test_experiments.py run on fake tasks whose rules share
features by design; this one renders the six real tasks in SAPIEN (2 demos per object set, 6
per task: the smallest world the benchmark's N = 5 allows), takes their ground-truth affordance
parts and rules, and runs the paper's benchmark with a reduced sampler budget. The bar is the
paper's own claim, not a figure fitted to our output: the meta prior more than doubles the
uniform prior's recall. The control: a meta prior learned from the other tasks' labels permuted
at random must select worse (lower precision and recall) than the one learned from the true
labels. It keeps much of the recall lead all the same (measured: recall 0.71 against the true
labels' 0.89 and the uniform prior's 0.16; precision 0.14 against 0.30 and 0.17), because the
paper's training set (half the positives and as many negatives) gives the meta prior a base rate
of about one half, against the uniform prior's c ≈ 0.085: the recall lead alone does not show
that relevance transferred; the shuffled control does.
"""

import dataclasses

import numpy as np
import pytest

from skillprior.experiments.feature_selection import run_feature_selection
from skillprior.learn.task_skills import load_skills
from skillprior.sim.tasks import TASK_NAMES

SSVS = {"num_samples": 400, "warmup": 100, "num_chains": 2}


@pytest.fixture(scope="module")
def world_skills(rendered_task):
    """The oracle parts' skills of conftest's rendered world (the files tests/test_tasks.py
    checks; no head Kinect: the oracle's fused models and true poses do not need it)."""
    # asked for last task first: a worker rendering test_tasks.py's files at the same time
    # starts at the first, so the two build different files until they meet
    files = {name: rendered_task(name, seed=0, n_per_set=2) for name in reversed(TASK_NAMES)}
    return load_skills({name: files[name] for name in TASK_NAMES}, parts="oracle")


@pytest.fixture(scope="module")
def true_labels_result(world_skills):
    return run_feature_selection(world_skills, repetitions=2, seed=0, ssvs=SSVS)["summary"]


def test_meta_prior_more_than_doubles_the_uniform_recall_on_the_world_rules(true_labels_result):
    meta, uniform = true_labels_result["meta"], true_labels_result["uniform"]
    assert meta["recall"] > 2 * uniform["recall"], (meta, uniform)


def test_shuffled_meta_labels_select_worse(world_skills, true_labels_result):
    """Sabotage: the meta prior learns from the other tasks' labels permuted at random (same
    count, wrong features); each task's skills are still scored against their true labels."""
    rng = np.random.default_rng(0)
    precision = recall = 0.0
    tasks = sorted({sd.task for sd in world_skills.values()})
    for task in tasks:
        skills = {}
        for name, sd in world_skills.items():
            if sd.task != task:
                labels = sd.labels.reshape(-1)[rng.permutation(sd.labels.size)]
                sd = dataclasses.replace(sd, labels=labels.reshape(sd.labels.shape))
            skills[name] = sd
        targets = [n for n, sd in skills.items() if sd.task == task]
        res = run_feature_selection(skills, targets=targets, repetitions=2, seed=0, ssvs=SSVS)
        w = len(targets) / len(world_skills)
        precision += w * res["summary"]["meta"]["precision"]
        recall += w * res["summary"]["meta"]["recall"]
    true_meta = true_labels_result["meta"]
    assert precision < true_meta["precision"], (precision, true_meta)
    assert recall < true_meta["recall"], (recall, true_meta)

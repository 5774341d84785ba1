"""What makes the main job's experiment runs faster gives the same numbers: loading once
(learn.task_skills.loaded_once: each task file read once, each kind of parts' skills computed once)
and the padded features' prior (skillprior.learn.batch.PAD_PRIOR)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from skillprior.data import read_task, write_task
from skillprior.experiments.feature_selection import run_feature_selection
from skillprior.experiments.goal_prediction import run_goal_prediction
from skillprior.learn import task_skills as data_module
from skillprior.learn.task_skills import load_skills, loaded_once, read_task_file
from skillprior.runs.folders import clean_json
from skillprior.sim import fake

TINY = {"num_samples": 60, "warmup": 15, "num_chains": 2}


@pytest.fixture(scope="module")
def files(fake_tasks):
    d = fake_tasks(n_per_set=3, seed=0)
    return {t: d / f"{t}.h5" for t in fake.TASK_NAMES}


def _counting_reads(monkeypatch) -> list:
    """Count the real read_task calls made through experiments.data (the reads still happen)."""
    calls = []

    def counted(path):
        calls.append(str(path))
        return read_task(path)

    monkeypatch.setattr(data_module, "read_task", counted)
    return calls


def test_inside_the_block_each_file_is_read_once_and_its_skills_computed_once(files,
                                                                              monkeypatch):
    calls = _counting_reads(monkeypatch)
    with loaded_once():
        first = load_skills(files)
        second = load_skills(files)
        oracle_again = load_skills(files, parts="oracle")
        assert all(second[s] is first[s] and oracle_again[s] is first[s] for s in first)
        for path in files.values():
            read_task_file(path)
        assert sorted(calls) == sorted(str(p) for p in files.values())  # six reads in all
    # outside the block nothing is kept: every load reads and computes anew
    a, b = load_skills(files), load_skills(files)
    assert len(calls) == 3 * len(files)
    assert a["place"] is not b["place"]
    np.testing.assert_array_equal(a["place"].phi, b["place"].phi)


def test_a_reused_skill_is_read_only_and_equal_to_a_fresh_load(files):
    fresh = load_skills(files)
    with loaded_once():
        kept = load_skills(files)
        sd = kept["push"]
        with pytest.raises(ValueError, match="read-only"):
            sd.phi[0, 0] = 1.0
        for s, f in fresh.items():
            for name in ("phi", "meta", "labels", "w_target", "start", "goal", "duration"):
                np.testing.assert_array_equal(getattr(kept[s], name), getattr(f, name))
            assert kept[s].feature_names == f.feature_names


def test_experiments_on_reused_skills_give_the_same_numbers(files):
    def both(skills):
        fs = run_feature_selection(skills, repetitions=2, seed=3, ssvs=TINY)
        gp = run_goal_prediction(skills, repetitions=2, seed=3, ssvs=TINY,
                                 min_std=0.001, rtol=0.01)
        return clean_json({k: (fs[k], gp[k]) for k in ("summary", "trials", "per_skill")})

    expected = both(load_skills(files))
    with loaded_once(), warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. torch refusing a read-only numpy array
        load_skills(files)
        got = both(load_skills(files))  # the second load is the reused one
    assert got == expected


def test_a_file_rewritten_inside_the_block_is_read_again(tmp_path):
    path = tmp_path / "place.h5"
    write_task(path, fake.fake_task("place", seed=0, n_per_set=2))
    with loaded_once():
        before = load_skills({"place": path})["place"]
        write_task(path, fake.fake_task("place", seed=1, n_per_set=2))
        after = load_skills({"place": path})["place"]
    assert after is not before
    assert not np.array_equal(after.phi, before.phi)
    np.testing.assert_array_equal(after.phi, load_skills({"place": path})["place"].phi)


def test_a_file_of_another_task_is_refused_also_when_reused(files):
    with loaded_once():
        load_skills({"cut": files["cut"]})
        with pytest.raises(ValueError, match="holds task 'cut', expected 'pour'"):
            load_skills({"pour": files["cut"]})


def test_nested_blocks_share_the_outer_store(files):
    with loaded_once():
        outer = load_skills({"tilt": files["tilt"]})["tilt"]
        with loaded_once():
            inner = load_skills({"tilt": files["tilt"]})["tilt"]
        assert load_skills({"tilt": files["tilt"]})["tilt"] is outer is inner


def test_the_padded_features_prior_changes_no_result():
    """Padding with prior PAD_PRIOR (1e-6) instead of 1/2 only spares the sampler refactoring
    on flips of all-zero rows: every problem's selection, inclusion probabilities and weights
    are the same to the bit (a real feature's prior of 1/2 would change them: the control)."""
    from skillprior.learn.batch import PAD_PRIOR, SSVSBatch

    rng = np.random.default_rng(5)
    problems = []
    for m in (4, 9, 7):
        phi = rng.normal(size=(m, 5))
        w = np.outer(phi[0], np.ones(5)) + 0.05 * rng.normal(size=(5, 5))
        problems.append((phi, w, np.full(m, 0.2)))

    def run(pad_prior, prior_of_first=None):
        batch = SSVSBatch(pad_prior=pad_prior)
        for i, (phi, w, pr) in enumerate(problems):
            pr = pr.copy()
            if i == 0 and prior_of_first is not None:
                pr[-1] = prior_of_first
            batch.add(phi, w, pr)
        batch.run(seed=11, **TINY)
        return [(batch.selected(i), batch.inclusion_prob(i), *batch.coefficients(i))
                for i in range(len(batch))]

    assert PAD_PRIOR == 1e-6
    ours, half = run(PAD_PRIOR), run(0.5)
    for a, b in zip(ours, half, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    changed = run(PAD_PRIOR, prior_of_first=0.99)[0][1]  # a real feature's prior does matter
    assert not np.array_equal(changed, ours[0][1])

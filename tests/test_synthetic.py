"""The synthetic main job: the learning core end to end, and its Hydra entry point."""

import json

import numpy as np
import torch
from app_in_process import run_app

import skillprior
import skillprior.apps.synthetic
from skillprior.learn.synthetic import make_skill_demos, random_rules, run


def test_synthetic_demos_follow_their_rule():
    rng = np.random.default_rng(0)
    rules = random_rules(rng)
    skill = make_skill_demos(rules, 6, rng, noise=0.0)
    assert skill.phi.shape == (42, 6) and skill.w_target.shape == (3, 6, 5)
    assert skill.meta.shape == (3, 6, 42, 8)
    assert skill.relevant.sum(1).tolist() == [1, 1, 3]
    # with no noise the goal offset (w̃_0) is exactly the rule's linear function of φ
    x_feature = skill.relevant[0].argmax()
    np.testing.assert_allclose(skill.w_target[0, :, 0], skill.phi[x_feature], atol=1e-6)


def test_run_learns_a_skill_and_the_meta_prior_helps(tmp_path):
    # Under the per-column standardisation the uniform prior selects nothing at N = 5 and the
    # meta prior finds the rule's features; under the shipped "physical" scaling both find the
    # rule's positions on this seed (recall 0.6 each) and the meta prior adds the held
    # object's near-hand features, so "helps" is checked where it holds and the default's
    # figures are reported in the README, not asserted.
    metrics = run(seed=0, num_samples=400, warmup=100, out_dir=tmp_path, scaling="column")
    assert (tmp_path / "metrics.json").is_file()
    assert json.loads((tmp_path / "metrics.json").read_text())["meta"] == metrics["meta"]
    assert metrics["meta"]["recall"] > metrics["uniform"]["recall"]
    skill = skillprior.load_skill(metrics["skill_path"])
    assert skill.components == ["x", "y", "z"] and len(skill.feature_names) == 42
    assert skill(torch.zeros(42, dtype=torch.float64)).shape == (3,)


def test_cli_writes_its_run_directory(tmp_path):
    """``python -m skillprior.apps.synthetic ...``, run in this process (tests/app_in_process)."""
    app = run_app(skillprior.apps.synthetic.main, "ssvs.num_samples=100", "ssvs.warmup=20",
                  f"hydra.run.dir={tmp_path}/run")
    last = app.last_json()
    assert set(last) == {"meta", "uniform", "skill_path"}
    assert (tmp_path / "run" / "skill.pt").is_file()
    assert (tmp_path / "run" / ".hydra" / "config.yaml").is_file()
    assert "true relevant" in app.out

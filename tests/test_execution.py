"""Executing skills in new SAPIEN scenes (skillprior.sim.executor, skillprior.skill_plan,
skillprior.experiments.execution).

The harness tests sample the object meshes (``clouds="mesh"``), so they need no renderer; the
app test renders (head-Kinect capture and PNGs) on two freshly generated place demos.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from skillprior.experiments.execution import check_rules, execution_seed
from skillprior.features import ObjectParts as FeatureParts
from skillprior.features import object_features
from skillprior.sim.executor import ExecutionConfig, Executor, draw_objects
from skillprior.sim.generate import demo_seed
from skillprior.sim.tasks import get_task
from skillprior.sim.tasks.base import SLOTS, poses_to_xyzwxyz
from skillprior.skill import Skill
from skillprior.skill_plan import (
    OrientationPath,
    SkillPlan,
    feature_names_of,
    rule_skill,
    scene_features,
)

MESH = ExecutionConfig(clouds="mesh", png=False)
PLACE_DURATION = 2.6  # s, about the demos' mean


def _constant_skill(task, offset=(0.0, 0.0, 0.0)) -> Skill:
    """A skill that ignores every feature: its goal offset is ``offset`` (m)."""
    names = feature_names_of(task)
    bias = torch.zeros(3, 5, dtype=torch.float64)
    bias[:, 0] = torch.as_tensor(offset, dtype=torch.float64)
    return Skill(names, ["x", "y", "z"], torch.zeros(len(names), 3, 5), bias,
                 torch.zeros(3, len(names), dtype=torch.bool))


@pytest.fixture(scope="module")
def place():
    ex = Executor("place", MESH)
    return ex, ex.prepare(execution_seed(0, "place", 0), 0)


def test_seeds_and_objects_are_new():
    task = get_task("push")
    demo = {demo_seed(0, "push", k, i) for k in range(3) for i in range(5)}
    ours = {execution_seed(0, "push", i) for i in range(50)}
    assert len(ours) == 50 and not ours & demo
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(60):
        objects, sets = draw_objects(task, rng)
        assert len(set(sets)) > 1  # never a demonstrated combination
        assert [getattr(objects, s) for s in SLOTS] == \
            [getattr(task.object_sets[k], s) for k, s in zip(sets, SLOTS, strict=True)]
        seen.add(sets)
    assert len(seen) > 10


def test_scene_features_are_the_training_features(place):
    ex, scene = place
    state = scene.start
    parts = {s: ex.task.feature_parts(s, scene.parts[s]) for s in SLOTS}  # affordance labels
    values, names = scene_features(state.hand[:3, 3], parts, state.poses)
    assert names == feature_names_of(ex.task)
    assert len(names) == 6 * sum(len(p) for p in ex.task.task_part_names.values())
    objs = [FeatureParts(poses_to_xyzwxyz(state.poses[s][None]), parts[s].points,
                         parts[s].labels, len(parts[s].part_names)) for s in SLOTS]
    ref, _ = object_features(state.hand[None, :3, 3], objs, 0, 0)
    np.testing.assert_allclose(values, ref)
    # identity part map (the extracted-parts path) gives the same numbers
    identity = {s: list(range(1, len(parts[s].part_names) + 1)) for s in SLOTS}
    mapped, mapped_names = scene_features(state.hand[:3, 3], parts, state.poses, identity)
    assert mapped_names == names
    np.testing.assert_allclose(mapped, values)


def test_rule_skill_places_the_cup_on_a_new_scene(place):
    ex, scene = place
    assert len(set(scene.object_sets)) > 1
    plan = SkillPlan(rule_skill(ex.task, "place"), PLACE_DURATION)
    result = ex.execute(scene, {"place": plan})
    (out,) = result.outcomes
    assert out.success and out.reason == "ok", out
    # where the place docstring says the rule puts the cup, measured on the final poses (not the
    # goal error, which is the executed offset minus the rule's: zero here by construction): its
    # bottom's centre over the top's centre and its lowest point 3 mm above the top; 1-2 mm for
    # the part boxes the features see (sampled clouds) against the meshes' exact ones
    assert out.details["centre_offset"] < 0.002
    assert abs(out.details["height_above_top"] - 0.003) < 0.001


def test_zero_skill_fails_the_check(place):
    ex, scene = place
    result = ex.execute(scene, {"place": SkillPlan(_constant_skill(ex.task), PLACE_DURATION)})
    (out,) = result.outcomes
    assert not out.success and out.reason == "check"
    assert out.details["height_above_top"] > 0.05  # the cup stayed up in the air


def test_unreachable_rollout_is_a_failure_not_a_crash(place):
    ex, scene = place
    far = SkillPlan(_constant_skill(ex.task, (1.5, 0.0, 0.0)), PLACE_DURATION)
    result = ex.execute(scene, {"place": far})
    (out,) = result.outcomes
    # the arm cannot follow: a target missed, or a joint whipping round at the workspace's edge
    assert not out.success and out.reason in ("ik", "joint_jump")
    run = result.runs[0]
    assert run.problem == out.reason and run.problem_detail
    assert 1 <= out.steps < run.planned_steps  # stopped where the arm could not follow


def test_a_file_with_other_rules_is_refused():
    from types import SimpleNamespace

    task = get_task("place")
    rules = {s: task.rules[s].describe() for s in task.skills}
    check_rules(SimpleNamespace(attrs={"rules": rules}), task)  # the same rules: fine
    check_rules(SimpleNamespace(attrs={}), task)  # no record: fine
    rules["place"]["z"]["offset"] += 0.01
    with pytest.raises(ValueError, match="other rules for \\['place'\\]"):
        check_rules(SimpleNamespace(attrs={"rules": rules}), task, "place.h5")


def test_orientation_path_mean_and_clamp():
    t = np.linspace(0.0, 2.0, 21)
    paths = []
    for angle in (80.0, 100.0):
        R = np.stack([np.eye(3) @ _rot_x(np.radians(angle) * s) for s in t / 2.0])
        paths.append((t, R))
    path = OrientationPath.from_paths(paths)
    assert path.total_angle_deg == pytest.approx(90.0, abs=0.5)
    ends = path(np.array([0.0, 1.0, 1.3]))
    assert np.allclose(ends[0], np.eye(3)) and np.allclose(ends[1], ends[2])


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def test_failed_prep_hands_over_a_teacher_prep_state():
    ex = Executor("push", MESH)
    scene = ex.prepare(execution_seed(0, "push", 0), 0)
    task = ex.task
    rule = {s: SkillPlan(rule_skill(task, s), 2.3) for s in task.skills}
    ok = ex.execute(scene, rule)
    assert [(o.success, o.started_from) for o in ok.outcomes] == \
        [(True, "start"), (True, "learned")], ok.outcomes
    broken = {"push_prep": SkillPlan(_constant_skill(task), 2.3), "push": rule["push"]}
    res = ex.execute(scene, broken)
    prep, push = res.outcomes
    assert not prep.success and prep.reason == "check"
    assert push.started_from == "teacher" and push.success, push


CONF = Path(__file__).resolve().parents[1] / "conf"


@pytest.fixture(scope="module")
def place_file(tmp_path_factory) -> Path:
    from skillprior.sim.dataset import write_task
    from skillprior.sim.generate import generate_task

    d = tmp_path_factory.mktemp("exec_data")
    write_task(d / "place.h5", generate_task("place", seed=0, n_per_set=1,
                                             object_sets=[0, 1], progress=False))
    return d


def test_app_last_line_is_json_with_success(place_file, tmp_path):
    run = tmp_path / "run"
    args = ["experiment=execution", "task=place", f"data_dir={place_file}",
            "prior@priors.meta=ground_truth", "experiment.executions=1", "progress=false",
            f"hydra.run.dir={run}"]

    def call():
        proc = subprocess.run([sys.executable, "-m", "skillprior.experiment", *args],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-4000:]
        return json.loads(proc.stdout.strip().splitlines()[-1])

    out = call()
    assert set(out["success"]) == {"overall", "place"}
    assert out["success"]["overall"] == out["success"]["place"]
    # the app's number is the library's for the same seed and settings: the skills it saved,
    # executed by run_execution in the same scene (the resolved config; no training, no PNG)
    import dataclasses

    from omegaconf import OmegaConf

    from skillprior.experiments.execution import run_execution

    resolved = OmegaConf.to_container(OmegaConf.load(run / ".hydra" / "config.resolved.yaml"))
    config = dataclasses.replace(ExecutionConfig.from_mapping(resolved["experiment"]), png=False)
    lib = run_execution({"place": place_file / "place.h5"}, None, {"meta": "ground_truth"},
                        tmp_path / "lib", seed=int(resolved["seed"]), config=config,
                        skill_dir=run / "skills" / "meta")
    assert out["success"] == lib["summary"]["success"]
    app_trials = json.loads((run / "metrics.json").read_text())["trials"]
    assert [(t["success"], t["reason"], t["seed"]) for t in app_trials] == \
        [(t["success"], t["reason"], t["seed"]) for t in lib["trials"]]
    assert out["experiment"] == "execution" and out["skipped"] is False
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["status"] == "complete" and len(metrics["trials"]) == 1
    assert (run / "png" / "place_e0.png").is_file()
    assert (run / "skills" / "meta" / "place" / "skill.pt").is_file()
    assert call()["skipped"] is True  # resumed: same config, complete metrics

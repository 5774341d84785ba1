"""Executing skills in new SAPIEN scenes (skillprior.sim.execute.executor, skillprior.skill.plan,
skillprior.experiments.execution).

The harness tests sample the object meshes (``clouds="mesh"``), so they need no renderer; the
app test renders (head-Kinect capture and PNGs) on two freshly generated place demos.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from skillprior.experiments.execution import (
    check_rules,
    execution_seed,
    instance_sets,
    transferred_parts,
)
from skillprior.features import ObjectParts as FeatureParts
from skillprior.features import object_features
from skillprior.geometry import poses_to_xyzwxyz
from skillprior.names import SLOTS
from skillprior.perception.part_transfer import PartLibrary, PartPrototype, UnseenObjectError
from skillprior.sim.execute.controls import feature_names_of, rule_skill
from skillprior.sim.execute.executor import ExecutionConfig, Executor, draw_objects
from skillprior.sim.tasks import get_task
from skillprior.sim.teach.generate import demo_seed
from skillprior.skill import Skill
from skillprior.skill.plan import (
    SABOTAGE_OFFSET,
    OrientationPath,
    SkillPlan,
    displaced_skill,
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


def test_rule_skill_places_the_cup_on_a_new_scene(place, place_physx):
    """The rule executed in PhysX in the place fixture's scene (conftest's place_physx: the
    same seed and settings, shared with test_physical.py)."""
    _, scene = place
    assert len(set(scene.object_sets)) > 1
    out = place_physx["rule"][0]
    assert out.success and out.reason == "ok", out
    # where the place docstring says the rule puts the cup, measured on the final poses (not the
    # goal error, which is the executed offset minus the rule's: zero here by construction): its
    # bottom's centre over the top's centre and, released 3 mm above the top in PhysX, resting
    # on it; 1-2 mm for the part boxes the features see (sampled clouds) against the meshes'
    # exact ones
    assert out.details["centre_offset"] < 0.002
    assert abs(out.details["height_above_top"]) < 0.001 and out.details["rests_on_target"]


def test_zero_skill_fails_the_check(place):
    ex, scene = place
    result = ex.execute(scene, {"place": SkillPlan(_constant_skill(ex.task), PLACE_DURATION)})
    (out,) = result.outcomes
    assert not out.success and out.reason == "check"
    # the hand stayed where it was and let go: the cup fell, not onto the can
    assert abs(out.details["height_above_top"]) > 0.05 and not out.details["rests_on_target"]


def test_displaced_skill_moves_the_goal_and_nothing_else():
    task = get_task("push")
    skill = rule_skill(task, "push_prep")
    moved = displaced_skill(skill, SABOTAGE_OFFSET)
    phi = torch.as_tensor(np.random.default_rng(0).normal(0.0, 0.1, len(skill.feature_names)))
    np.testing.assert_allclose((moved(phi) - skill(phi)).numpy(), [0.05, 0.0, 0.0], atol=1e-12)
    # the same path shape: the Gaussians' weights are untouched
    np.testing.assert_array_equal(moved.weights.numpy(), skill.weights.numpy())
    np.testing.assert_array_equal(moved.bias[:, 1:].numpy(), skill.bias[:, 1:].numpy())
    assert moved.metadata["goal_displacement"] == [0.05, 0.0, 0.0]
    with pytest.raises(ValueError, match="3 finite numbers"):
        displaced_skill(skill, [0.05, 0.0])


def test_sabotaged_control_runs_a_displaced_goal_and_fails(place_physx):
    ok, bad = place_physx["rule"][0], place_physx["displaced"][0]
    assert ok.success and np.allclose(ok.goal_error_cm, 0.0, atol=1e-6)
    # the executed goal is the rule's moved 5 cm along the task frame's x (and nothing else)
    np.testing.assert_allclose(bad.goal_error_cm, [5.0, 0.0, 0.0], atol=1e-3)
    assert not bad.success and bad.reason in ("check", "collision"), bad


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


@pytest.mark.slow  # 22.6 s, 5-10 s of it rendering the demos (rendered_task)
def test_app_last_line_is_json_with_the_priors_and_controls(rendered_task, tmp_path):
    """``python -m skillprior.apps.experiment experiment=execution ...``, run in this process
    (tests/app_in_process), on two place demos without perception (the oracle parts and
    the rules read none of it)."""
    from app_in_process import run_app

    import skillprior.apps.experiment

    task_file = rendered_task("place", seed=0, n_per_set=1, object_sets=[0, 1])
    run = tmp_path / "run"
    args = ["experiment=execution", "task=place", f"data_dir={task_file.parent}",
            "prior@priors.meta=ground_truth", "experiment.priors=[meta]",
            "experiment.executions=1", "progress=false", f"hydra.run.dir={run}"]

    def call():
        return run_app(skillprior.apps.experiment.main, *args).last_json()

    out = call()
    assert {"meta", "ground_truth", "sabotaged", "physics_steps", "execution_parts"} <= set(out)
    assert out["execution_parts"] == "oracle" and isinstance(out["physics_steps"], int)
    assert out["priors"] == ["meta"] and out["controls"] == ["ground_truth", "sabotaged"]
    for name in ("meta", "ground_truth", "sabotaged"):
        assert set(out[name]["success"]) == {"overall", "place"}
        assert 0.0 <= out[name]["success"]["overall"] <= 1.0
        assert set(out[name]["failures_by_skill"]) == {"place"}
        # per-skill reasons: one label per failed execution; wall time of its one execution
        assert set(out[name]["reasons"]) == {"place"}
        assert sum(out[name]["reasons"]["place"].values()) == \
            sum(out[name]["failures_by_skill"]["place"].values())
        wall = out[name]["wall_s_per_execution"]
        assert wall["n"] == 1 and set(wall["tasks"]) == {"place"}
        assert 0.0 < wall["median"] == wall["tasks"]["place"] < out["wall_s"]["total"]
    assert out["wall_s"]["execute"] <= out["wall_s"]["total"]
    assert out["meta"]["success"]["overall"] == out["meta"]["success"]["place"]
    assert "paper_overall" not in out["meta"]  # a ground-truth prior under the name meta
    # the app's number is the library's for the same seed and settings: the skills it saved,
    # executed by run_execution in the same scene (the resolved config; no training, no PNG)
    import dataclasses

    from omegaconf import OmegaConf

    from skillprior.experiments.execution import run_execution

    resolved = OmegaConf.to_container(OmegaConf.load(run / ".hydra" / "config.resolved.yaml"))
    config = dataclasses.replace(ExecutionConfig.from_mapping(resolved["experiment"]), png=False)
    lib = run_execution({"place": task_file}, None, {"meta": "ground_truth"},
                        tmp_path / "lib", seed=int(resolved["seed"]), config=config,
                        skill_dir=run / "skills" / "meta")
    for name in ("meta", "ground_truth", "sabotaged"):
        assert out[name]["success"] == lib["summary"][name]["success"]
    app_trials = json.loads((run / "metrics.json").read_text())["trials"]
    assert [(t["prior"], t["success"], t["reason"], t["seed"]) for t in app_trials] == \
        [(t["prior"], t["success"], t["reason"], t["seed"]) for t in lib["trials"]]
    # the controls ran in the same scene: the rule's goal exactly, and the rule's displaced 5 cm
    # along the task frame's x
    rows = {t["prior"]: t for t in lib["trials"]}
    assert rows["ground_truth"]["seed"] == rows["sabotaged"]["seed"] == rows["meta"]["seed"]
    np.testing.assert_allclose(rows["ground_truth"]["goal_error_cm"], 0.0, atol=1e-6)
    np.testing.assert_allclose(rows["sabotaged"]["goal_error_cm"], [5.0, 0.0, 0.0], atol=1e-3)
    assert out["experiment"] == "execution" and out["skipped"] is False
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["status"] == "complete" and len(metrics["trials"]) == 3
    for t in metrics["trials"]:  # a failure label exactly where the skill failed
        assert (t["failure"] is None) == bool(t["success"]), t
        assert t["failure"] is None or t["failure"].startswith(t["reason"]), t
    assert (run / "png" / "place_e0_meta.png").is_file()
    assert not list((run / "png").glob("*_sabotaged.png"))  # the controls are not pictured
    assert (run / "skills" / "meta" / "place" / "skill.pt").is_file()
    assert call()["skipped"] is True  # resumed: same config, complete metrics


@pytest.mark.slow  # 1-2.5 min on 2 shared cores: 2 PhysX scenes twice, two spawned workers
def test_scenes_in_worker_processes_give_the_serial_results(rendered_task, tmp_path):
    """The scenes run in two spawned processes (SAPIEN and PhysX in each) give exactly the
    trials, scenes and numbers of one process with the same seed, in the same order."""
    import dataclasses

    from skillprior.experiments.execution import run_execution

    task_file = rendered_task("place", seed=0, n_per_set=1, object_sets=[0, 1])
    config = dataclasses.replace(ExecutionConfig(), executions=2, png=False)
    runs = {w: run_execution({"place": task_file}, None, {"rule": "ground_truth"},
                             tmp_path / f"w{w}", seed=4, config=config, workers=w,
                             controls=["sabotaged"])
            for w in (1, 2)}
    serial, parallel = runs[1], runs[2]
    assert serial["summary"]["wall_s"]["workers"] == 1
    assert parallel["summary"]["wall_s"]["workers"] == 2
    assert len(serial["trials"]) == 2 * 2 and serial["physics_steps"] > 0
    assert parallel["trials"] == serial["trials"]  # every field, goal errors and details too
    assert parallel["physics_steps"] == serial["physics_steps"]
    assert parallel["rejected_scenes"] == serial["rejected_scenes"]
    strip = ("seconds", "prepare_s", "png_s")  # wall times differ
    assert [{k: v for k, v in sc.items() if k not in strip} for sc in parallel["scenes"]] == \
        [{k: v for k, v in sc.items() if k not in strip} for sc in serial["scenes"]]
    for name in ("rule", "sabotaged"):
        assert parallel["summary"][name]["success"] == serial["summary"][name]["success"]
    assert [sc["execution"] for sc in serial["scenes"]] == [0, 1]


def test_scene_workers_follow_the_job_budget(monkeypatch):
    from skillprior.experiments.scene_pool import WORKERS_ENV, ordered_map, scene_workers

    monkeypatch.delenv(WORKERS_ENV, raising=False)
    monkeypatch.delenv("SKILLPRIOR_JOB_THREADS", raising=False)
    monkeypatch.delenv("SLURM_CPUS_PER_TASK", raising=False)
    monkeypatch.setattr("skillprior.experiments.scene_pool.available_cores", lambda: 4)
    assert scene_workers(None, 18) == 4 and scene_workers(None, 3) == 3
    assert scene_workers(1, 18) == 1 and scene_workers(8, 2) == 2
    monkeypatch.setenv("SKILLPRIOR_JOB_THREADS", "2")  # a sweep's budget per job
    assert scene_workers(None, 18) == 2
    monkeypatch.setenv(WORKERS_ENV, "3")  # an explicit count wins
    assert scene_workers(None, 18) == 3
    with pytest.raises(ValueError, match="workers: expected a positive integer, got 0"):
        scene_workers(0, 5)
    assert list(ordered_map(lambda j: j * j, [3, 1, 2], 1)) == [9, 1, 4]


# -- parts at execution: extracted parts transferred from the demos --------------------------


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return np.count_nonzero(a & b) / max(np.count_nonzero(a | b), 1)


def _random_pose(rng) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return T


def test_transferred_parts_on_a_new_pose_match_the_demo_labels():
    from skillprior.sim.world.objects import make_object

    rng = np.random.default_rng(3)
    model = make_object("mug")
    # the "demo" clouds: points with part labels (several demos' worth: 20k points, ~1.5 mm apart)
    demo_pts, _, demo_lab = model.sample_points(20000, rng)
    demo_lab = demo_lab.astype(np.int64)
    n = len(model.part_names)
    library = PartLibrary({("o1", 0): PartPrototype(demo_pts, demo_lab, n)})
    # the same cloud after a rigid motion (a new pose in the world): labels exactly the demo's
    T = _random_pose(rng)
    world = demo_pts @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_array_equal(library.transfer(("o1", 0), world, pose=T), demo_lab)
    # a new scan of the object (fresh samples) at another pose: every part's IoU near 1, but for
    # the mug's opening, a rim ring about as wide as the points' spacing (its boundary points
    # go either way)
    new_pts, _, new_gt = model.sample_points(3000, rng)
    T2 = _random_pose(rng)
    got = library.transfer(("o1", 0), new_pts @ T2[:3, :3].T + T2[:3, 3], pose=T2)
    ious = {name: _iou(got == i, new_gt == i) for i, name in enumerate(model.part_names)}
    assert ious.pop("opening") > 0.5
    assert min(ious.values()) > 0.95, ious
    # a wrong pose (the object's frame not undone) does not match: the test can fail
    wrong = library.transfer(("o1", 0), new_pts @ T2[:3, :3].T + T2[:3, 3])
    assert min(_iou(wrong == i, new_gt == i) for i in range(n)) < 0.5


def test_an_object_no_demo_showed_has_no_parts_to_transfer():
    from types import SimpleNamespace

    from skillprior.data.affordance import LabelledCloud

    task = get_task("place")
    pts = np.random.default_rng(0).normal(size=(50, 3))
    labels = np.zeros(50, dtype=np.int64)
    seen = {(slot, 0): PartPrototype(pts, labels, 1) for slot in SLOTS}
    library = PartLibrary(seen)
    parts = {slot: LabelledCloud(pts, labels, ("a",)) for slot in SLOTS}
    scene = SimpleNamespace(object_sets=(0, 0, 0), objects=task.object_sets[0], parts=parts)
    out = transferred_parts(library, task, scene)
    assert {s: p.part_names for s, p in out.items()} == {s: ("extracted_1",) for s in SLOTS}
    scene.object_sets = (0, 2, 0)  # o2 from object set 2: no demo of set 2 in the library
    with pytest.raises(UnseenObjectError, match=r"\('o2', 2\).*in no demonstration"):
        transferred_parts(library, task, scene)
    # an object outside the task's object sets is named as such
    alien = SimpleNamespace(object_sets=(), parts=parts, objects=task.object_sets[0].replace(
        o1=get_task("push").object_sets[0].o1))
    with pytest.raises(UnseenObjectError, match="none of the task's object sets"):
        instance_sets(task, alien)


def test_part_library_groups_the_demos_by_instance(monkeypatch):
    from types import SimpleNamespace

    import skillprior.learn.task_skills as data_module
    from skillprior.experiments.execution import part_library
    from skillprior.features import ObjectParts as DemoParts

    task = get_task("place")
    rng = np.random.default_rng(1)
    demos, per_demo = [], []
    for k in (0, 0, 1):  # two demos of object set 0, one of set 1
        objects = {s: SimpleNamespace(name=getattr(task.object_sets[k], s).name) for s in SLOTS}
        demos.append(SimpleNamespace(object_set=k, seed=len(demos), objects=objects))
        per_demo.append({s: DemoParts(np.zeros((1, 7)), rng.normal(size=(20, 3)),
                                      np.repeat([0, -1], 10), 1) for s in SLOTS})
    monkeypatch.setattr(data_module, "extracted_parts", lambda data: (per_demo, None))
    library = part_library(SimpleNamespace(demos=demos), task)
    assert set(library.prototypes) == {(s, k) for s in SLOTS for k in (0, 1)}
    assert len(library.prototypes[("o1", 0)].points) == 40  # the union of both demos of set 0
    assert ("o1", 2) not in library
    demos[2].objects["o2"].name = "not_the_sets_object"
    with pytest.raises(ValueError, match="shows 'not_the_sets_object' in o2"):
        part_library(SimpleNamespace(demos=demos), task)


def test_part_library_maps_segment_framed_models_into_the_object_frame(monkeypatch):
    """A truth-free demo's model is in its segment's frame (``model_frames``: T_object_model):
    its prototype points are the model's points in the object's frame, where the new scenes'
    clouds are; a demo without model frames (or with identity ones) keeps its points."""
    from types import SimpleNamespace

    import skillprior.learn.task_skills as data_module
    from skillprior.experiments.execution import part_library
    from skillprior.features import ObjectParts as DemoParts

    task = get_task("place")
    rng = np.random.default_rng(2)
    T = _random_pose(rng)  # the model's frame in the object's
    obj = rng.normal(size=(20, 3))  # the same points in the object's frame, in both demos
    model = (obj - T[:3, 3]) @ T[:3, :3]  # ... and in the model's frame
    objects = {s: SimpleNamespace(name=getattr(task.object_sets[0], s).name) for s in SLOTS}
    framed = SimpleNamespace(settings={"use_truth": False,
                                       "model_frames": {"o1": T.reshape(-1).tolist(),
                                                        "o2": np.eye(4).reshape(-1).tolist()}})
    demos = [SimpleNamespace(object_set=0, seed=0, objects=objects, kinect=framed),
             SimpleNamespace(object_set=0, seed=1, objects=objects, kinect=None)]
    labels = np.repeat([0, -1], 10)
    per_demo = [{s: DemoParts(np.zeros((1, 7)), model if s == "o1" else obj, labels, 1)
                 for s in SLOTS},
                {s: DemoParts(np.zeros((1, 7)), obj, labels, 1) for s in SLOTS}]
    monkeypatch.setattr(data_module, "extracted_parts", lambda data: (per_demo, None))
    library = part_library(SimpleNamespace(demos=demos), task)
    for slot in SLOTS:  # every instance: both demos' clouds on the object-frame points
        np.testing.assert_allclose(library.prototypes[(slot, 0)].points, np.vstack([obj, obj]),
                                   atol=1e-12)
    assert np.abs(model - obj).max() > 0.01  # the test can fail: the two frames differ


# -- failure reasons and wall times in the summary --------------------------------------------


def test_failure_label_names_what_failed():
    from skillprior.sim.execute.executor import SkillOutcome, failure_label

    assert failure_label("check", (), ("edge_above_table",)) == "check: edge_above_table"
    assert failure_label("check") == "check"  # a check that names no term
    assert failure_label("collision", ["arm-table:r_forearm_link", "arm-table:r_elbow_flex_link",
                                       "o1-o3"]) == "collision: arm-table, o1-o3"
    assert failure_label("knocked_off", ["knocked_off:o2"]) == "knocked_off: o2"
    assert failure_label("ik") == "ik"
    ok = SkillOutcome("place", True, "ok", {}, "start", None, 3)
    bad = SkillOutcome("place", False, "check", {}, "start", None, 3,
                       failed_terms=("rests_on_target",))
    assert ok.failure is None and bad.failure == "check: rests_on_target"
    # the PNG strip's title says the same
    from skillprior.experiments.execution import _png_title

    objects = {"o1": "cup", "o2": "can"}
    assert _png_title("place", 0, bad, "meta", objects) == (
        "place #0, place (meta): FAILED (check: rests_on_target); o1 cup, o2 can")
    assert _png_title("place", 0, ok, "meta", objects).endswith(": success; o1 cup, o2 can")


def test_success_of_names_the_failed_terms():
    from skillprior.sim.tasks.outcomes import Success

    s = Success.of({"height": True, "offset": False, "rests": False}, {"height": 0.01})
    assert not s and s.failed == ("offset", "rests") and s.details == {"height": 0.01}
    assert Success.of({"height": True}) and Success.of({"height": True}).failed == ()


def test_summary_counts_reasons_per_skill_and_wall_medians():
    from skillprior.experiments.execution import summarise

    def row(task, skill, ok, failure=None):
        return {"task": task, "skill": skill, "success": float(ok),
                "reason": "ok" if ok else failure.split(":")[0], "failure": failure}

    trials = [row("cut", "cut_prep", True), row("cut", "cut", False, "check: edge_above_table"),
              row("cut", "cut_prep", False, "collision: arm-table"),
              row("cut", "cut", False, "check: edge_above_table"),
              row("place", "place", False, "collision: arm-table")]
    out = summarise(trials, ["cut_prep", "cut", "place"],
                    [("cut", 4.0), ("cut", 10.0), ("cut", 5.0), ("place", 2.0)])
    assert out["reasons"] == {"cut_prep": {"collision: arm-table": 1},
                              "cut": {"check: edge_above_table": 2},
                              "place": {"collision: arm-table": 1}}
    assert out["failures_by_skill"]["cut"] == {"check": 2}
    assert out["wall_s_per_execution"] == {"median": 4.5, "tasks": {"cut": 5.0, "place": 2.0},
                                           "n": 4}
    assert out["success"]["overall"] == pytest.approx(0.2)

"""The six tasks and the kinaesthetic teacher: declarations, rules, paths, recorded demos.

The recorded-demo tests check every demo of conftest's rendered task files: seed 0, two demos
per object set of every task (36 demos), without the head Kinect (none of these tests reads
it); tests/test_world_priors.py and tests/test_demo_shapes.py read the same files.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import torch

from skillprior.data import read_task, write_task
from skillprior.data.affordance import LabelledCloud
from skillprior.geometry import pose, quat_to_matrix, rot, xyzwxyz_to_poses
from skillprior.names import WHOLE
from skillprior.perception.environment import environment_clouds
from skillprior.perception.local_features import edge_normals
from skillprior.perception.part_sets import PerceptionWarning
from skillprior.perception.parts import extract_parts
from skillprior.robot import pr2_arm
from skillprior.sim.tasks import (
    TASK_NAMES,
    PartFeatures,
    Waypoint,
    declared_structure,
    feature_counts,
    get_task,
    pos,
    relevance_fraction,
    size,
)
from skillprior.sim.tasks.pour import PourTask
from skillprior.sim.tasks.rules import Goal, SkillRule
from skillprior.sim.teach.demonstrator import (
    DemonstratorConfig,
    check_demo,
    plan_path,
    rule_residuals,
    skill_features,
)

IK_SLACK = 1.5e-3  # the IK tolerance (0.5 mm) plus margin, on top of a rule's noise bound


# --------------------------------------------------------------------------------------------
# declarations (no rendering)
# --------------------------------------------------------------------------------------------


def test_six_tasks_nine_skills():
    skills = [s for name in TASK_NAMES for s in get_task(name).skills]
    assert TASK_NAMES == ("place", "push", "tilt", "cut", "pour", "wipe")
    assert len(skills) == 9
    for name in ("push", "wipe", "cut"):
        assert get_task(name).skills == (f"{name}_prep", name)


@pytest.mark.parametrize("name", TASK_NAMES)
def test_declarations_are_consistent(name):
    task = get_task(name)
    task.check()  # 3 sets, a rule per skill, terms name existing parts
    assert set(task.part_names) == {"o1", "o2", "o3"}
    relevant = {t["object"] for rel in task.relevance().values()
                for terms in rel.values() for t in terms}
    assert 1 <= len(relevant) <= 2, relevant  # one or two relevant objects ...
    distractors = {"o1", "o2", "o3"} - relevant
    assert distractors  # ... and at least one distractor
    for objects in task.object_sets:
        roles = {slot: c.role for slot, c in objects.items()}
        assert roles["o1"] in ("grasped", "tool")
        assert all(roles[s] == "distractor" for s in distractors)


@pytest.mark.parametrize("name", TASK_NAMES)
def test_declared_structure_per_task(name):
    """Parts like the paper's (Fig. 6): each object is one part as a whole plus its affordance
    parts; a distractor is the whole only; 4–5 parts per scene, M = 20–35 per component."""
    task = get_task(name)
    parts = task.task_part_names
    assert all(p[0] == WHOLE for p in parts.values())
    n = sum(len(p) for p in parts.values())
    assert 4 <= n <= 5, (name, parts)
    relevant = {t["object"] for rel in task.relevance().values()
                for terms in rel.values() for t in terms}
    for slot in set(parts) - relevant:
        assert parts[slot] == (WHOLE,), (name, slot, "a distractor is one part")
    for slot in relevant:
        assert len(parts[slot]) >= 2, (name, slot, "a relevant object has an affordance part")
    for skill, (_, pairs) in feature_counts(task).items():
        assert 20 <= pairs // 3 <= 35, (skill, pairs // 3)
        assert pairs // 3 == 6 * n


def test_declared_structure_figures():
    ws = declared_structure()
    assert 4.0 <= ws["parts_per_scene"] <= 5.0, ws
    per_skill = ws["features_per_component"]["per_skill"]
    assert len(per_skill) == 9 and all(20 <= m <= 35 for m in per_skill.values()), per_skill
    assert ws["features_per_component"]["mean"] == pytest.approx(np.mean(list(per_skill.values())))
    assert 0.07 <= ws["relevant_fraction"] <= 0.13, ws["relevant_fraction"]
    # by hand: relevant pairs / all pairs over the nine skills
    rel = tot = 0
    for name in TASK_NAMES:
        task = get_task(name)
        m = 6 * sum(len(p) for p in task.task_part_names.values())
        for skill in task.skills:
            rel += sum(len(t) for t in task.relevance()[skill].values())
            tot += 3 * m
    assert ws["relevant_fraction"] == pytest.approx(rel / tot)
    assert ws["per_task"]["tilt"]["parts_per_scene"] == 4
    with pytest.raises(ValueError, match="tasks"):
        declared_structure([])


def test_affordance_labels_by_hand():
    """The pour task's bowl: the opening unites outer_lip, rim and inner_lip (catalogue labels
    2, 3, 4), everything else (and unknown points, −1) is in no affordance part."""
    task = get_task("pour")
    bowl = ("bottom", "outside", "outer_lip", "rim", "inner_lip", "inside")
    gt = np.array([0, 1, 2, 3, 4, 5, -1, 3, 2])
    np.testing.assert_array_equal(task.affordance_labels("o2", bowl, gt),
                                  [-1, -1, 0, 0, 0, -1, -1, 0, 0])
    assert task.affordance_labels("o2", bowl, gt).dtype == np.int64
    assert task.task_part_names["o2"] == (WHOLE, "opening")
    bottle = ("bottom", "body", "neck", "opening")
    np.testing.assert_array_equal(task.affordance_labels("o1", bottle, np.array([3, 2, 3, 0])),
                                  [0, -1, 0, -1])
    # a distractor has no affordance part: every point is in none
    np.testing.assert_array_equal(task.affordance_labels("o3", ("handle", "blade"),
                                                         np.array([0, 1])), [-1, -1])
    with pytest.raises(ValueError, match="unknown slot 'o4'"):
        task.affordance_labels("o4", bowl, gt)
    with pytest.raises(ValueError, match="'rim', which the object lacks"):
        task.affordance_labels("o2", ("bottom", "outside", "outer_lip", "opening", "inner_lip",
                                      "inside"), gt)
    with pytest.raises(ValueError, match="outside"):
        task.affordance_labels("o2", bowl, np.array([0, 6]))
    fp = task.feature_parts("o2", LabelledCloud(np.zeros((9, 3)), gt, bowl))
    assert fp.part_names == ("opening",)
    np.testing.assert_array_equal(fp.labels, [-1, -1, 0, 0, 0, -1, -1, 0, 0])


def test_affordance_boxes_are_the_unions_of_their_labels():
    """From clouds with a task: the whole is the all-points box, an affordance part the box of
    the catalogue parts it unites; the catalogue parts stay readable (for way points)."""
    rng = np.random.default_rng(0)
    task = get_task("pour")
    models = {slot: c.build() for slot, c in task.object_sets[0].items()}
    parts, poses = {}, {}
    for slot, m in models.items():
        pts, _, lab = m.sample_points(3000, rng)
        parts[slot] = LabelledCloud(pts, lab, m.part_names)
        poses[slot] = pose(rot("z", rng.uniform(-3, 3)), rng.uniform(0.4, 0.8, 3))
    f = PartFeatures.from_clouds(parts, poses, np.zeros(3), task)
    for slot in models:
        world = parts[slot].points @ poses[slot][:3, :3].T + poses[slot][:3, 3]
        np.testing.assert_allclose(f.low(slot, WHOLE), world.min(0), atol=1e-12)
        np.testing.assert_allclose(f.high(slot, WHOLE), world.max(0), atol=1e-12)
    lo = np.min([f.low("o2", p) for p in ("outer_lip", "rim", "inner_lip")], axis=0)
    hi = np.max([f.high("o2", p) for p in ("outer_lip", "rim", "inner_lip")], axis=0)
    np.testing.assert_allclose(f.low("o2", "opening"), lo, atol=1e-12)
    np.testing.assert_allclose(f.high("o2", "opening"), hi, atol=1e-12)
    assert f.len("o2", "opening")[2] > 0.012, "an opening region with a real thickness"
    without = PartFeatures.from_clouds(parts, poses, np.zeros(3))
    with pytest.raises(KeyError, match=r"no part o2\.opening"):
        without.pos("o2", "opening")


def test_check_rejects_bad_part_declarations():
    class Bad(PourTask):
        rules = {"pour": SkillRule(x=Goal(pos("o2", "rim", "x")))}  # noqa: RUF012 (catalogue-only part)

    with pytest.raises(ValueError, match="o2 has no part 'rim'"):
        Bad().check()

    class Clash(PourTask):  # "rim" also names a different catalogue part of the bowl
        affordance_parts = {"o1": {"opening": ("opening",)}, "o2": {"rim": ("outer_lip",)}}  # noqa: RUF012
        rules = {"pour": SkillRule()}  # noqa: RUF012

    with pytest.raises(ValueError, match="rename one"):
        Clash().check()

    class Missing(PourTask):
        affordance_parts = {"o2": {"lid": ("lid",)}}  # noqa: RUF012
        rules = {"pour": SkillRule()}  # noqa: RUF012

    with pytest.raises(ValueError, match="no catalogue part"):
        Missing().check()


def test_about_ten_percent_relevant():
    paper = relevance_fraction(granularity="paper")
    catalogue = relevance_fraction(granularity="catalogue")
    assert 0.06 <= paper <= 0.14, paper
    assert 0.03 <= catalogue <= paper
    for name in TASK_NAMES:
        for skill, (rel, _) in feature_counts(name, "paper").items():
            assert rel >= 1, f"{skill} has no relevant feature"
            assert 1 <= rel / 3 <= 5, (skill, rel)  # a few terms per component


@pytest.mark.parametrize("name", ["tilt", "pour"])
def test_relevance_crosses_dimensions(name):
    task = get_task(name)
    crossing = [(c, t) for rel in task.relevance().values() for c, terms in rel.items()
                for t in terms if t["kind"] == "pos" and t["axis"] != c]
    assert any(c == "y" and t["axis"] == "z" for c, t in crossing), crossing


def test_linear_expressions():
    expr = 2.0 * pos("o2", "top", "z") - pos("o1", "bottom", "z") - 0.5 * size("o1", "bottom", "x")
    expr = expr + 0.01 - pos("o2", "top", "z")
    assert {(t["object"], t["part"], t["kind"], t["axis"]): t["coef"] for t in expr.terms()} == {
        ("o2", "top", "pos", "z"): 1.0, ("o1", "bottom", "pos", "z"): -1.0,
        ("o1", "bottom", "len", "x"): -0.5}
    boxes = {"o1": {"bottom": (np.array([0.5, 0.0, 0.8]), np.array([0.06, 0.06, 0.0]))},
             "o2": {"top": (np.array([0.7, 0.1, 0.79]), np.array([0.1, 0.1, 0.0]))}}
    f = PartFeatures(boxes, origin=np.array([0.5, 0.0, 0.85]))
    assert expr(f) == pytest.approx((0.79 - 0.85) - (0.8 - 0.85) - 0.03 + 0.01)
    assert (pos("o1", "bottom", "x") - pos("o1", "bottom", "x")).terms() == []


# --------------------------------------------------------------------------------------------
# hand paths (no rendering)
# --------------------------------------------------------------------------------------------


def test_path_is_smooth_and_hits_the_way_points():
    rng = np.random.default_rng(0)
    start = pose(None, (0.55, -0.2, 0.9))
    via, goal = np.array([0.65, -0.1, 0.85]), np.array([0.7, 0.0, 0.75])
    path, index = plan_path(start, [Waypoint(via, 1.5), Waypoint(goal, 1.0, stop=True)], rng,
                            wobble_sd=0.0)
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[index[0], :3, 3], via, atol=1e-12)
    np.testing.assert_allclose(path[-1, :3, 3], goal, atol=1e-12)
    assert 1.2 * 30 <= index[0] <= 1.8 * 30 and 0.8 * 30 <= index[1] - index[0] <= 1.2 * 30
    vel = np.diff(path[:, :3, 3], axis=0) * 30
    acc = np.diff(vel, axis=0) * 30
    assert np.linalg.norm(vel[0]) < 0.01 and np.linalg.norm(vel[-1]) < 0.01  # starts, stops
    assert np.linalg.norm(acc, axis=1).max() < 1.5  # no kink at the via point (m/s²)


def test_pivot_path_turns_about_the_pivot():
    rng = np.random.default_rng(1)
    start = pose(None, (0.6, 0.1, 0.86))
    pivot = np.array([0.6, -0.02, 0.65])
    end_rot = rot("x", math.pi / 2)
    goal = pivot + end_rot @ (start[:3, 3] - pivot)
    path, _ = plan_path(start, [Waypoint(goal, 2.0, rot=end_rot, stop=True, pivot=pivot,
                                         wobble=0.0)], rng)
    radius = np.linalg.norm(path[:, :3, 3] - pivot, axis=1)
    np.testing.assert_allclose(radius, radius[0], atol=1e-9)
    # the hand's orientation turns with it: the start point rotated by it lies on the path
    for T in path[::7]:
        expected = pivot + T[:3, :3] @ (start[:3, 3] - pivot)
        np.testing.assert_allclose(T[:3, 3], expected, atol=1e-9)
    np.testing.assert_allclose(path[-1, :3, :3], end_rot, atol=1e-9)


# --------------------------------------------------------------------------------------------
# recorded demonstrations (rendering)
# --------------------------------------------------------------------------------------------


N_PER_SET = 2  # the world of tests/test_world_priors.py: one data set for both


@pytest.fixture(scope="module")
def recorded(rendered_task):
    """Two demos per object set of every task: name → TaskData."""
    return {name: read_task(rendered_task(name, seed=0, n_per_set=N_PER_SET))
            for name in TASK_NAMES}


def _all_demos(recorded):
    for name, data in recorded.items():
        for demo in data.demos:
            yield get_task(name), data, demo


def test_every_task_generates_and_writes(recorded, tmp_path):
    for name, data in recorded.items():
        assert [d.object_set for d in data.demos] == [0] * N_PER_SET + [1] * N_PER_SET \
            + [2] * N_PER_SET
        back = read_task(write_task(tmp_path / f"{name}.h5", data))
        assert back.task == name and back.skills == list(get_task(name).skills)
        assert back.relevance == get_task(name).relevance()
        np.testing.assert_array_equal(back.demos[2].joint_pos, data.demos[2].joint_pos)


def test_hand_pos_is_fk_of_joint_pos(recorded):
    kin = pr2_arm("right")
    for _, _, demo in _all_demos(recorded):
        p, q = kin.forward(torch.as_tensor(demo.joint_pos))
        err = np.linalg.norm(p.numpy() - demo.hand_pos, axis=1)
        assert err.max() < 1e-3, err.max()
        dots = np.abs(np.sum(q.numpy() * demo.hand_quat, axis=1))
        assert dots.min() > 1 - 1e-6
        assert list(demo.joint_names) == list(kin.joint_names)


def test_recorded_at_30_hz_with_varied_timing(recorded):
    lengths = []
    for _, _, demo in _all_demos(recorded):
        np.testing.assert_allclose(np.diff(demo.time), 1 / 30)
        steps = np.abs(np.diff(demo.joint_pos, axis=0))
        assert steps.max() < 0.15  # no jumps
        lengths.append(len(demo.time))
    assert len(set(lengths)) > 6  # durations vary between demos


def test_demonstrated_goal_follows_the_rule(recorded):
    for task, _, demo in _all_demos(recorded):
        for skill, residual in rule_residuals(task, demo).items():
            bounds = np.array([g.bound for g in task.rules[skill].goals()])
            assert np.all(np.abs(residual) <= bounds + IK_SLACK), (task.name, skill, residual)


def test_goal_rule_is_not_trivial(recorded):
    """Where the goals vary between demos (by > 2 cm), the rules predict them much better than
    their mean does, and that is most components (the test can fail). Components with a random
    part (the push distance) are left out."""
    varied = eligible = 0
    for name, data in recorded.items():
        task = get_task(name)
        for skill in task.skills:
            goals = np.array([d.hand_pos[d.segments[skill][1]] - d.hand_pos[d.segments[skill][0]]
                              for d in data.demos])
            resid = np.array([rule_residuals(task, d)[skill] for d in data.demos])
            for c, g in enumerate(task.rules[skill].goals()):
                spread = np.abs(goals[:, c] - goals[:, c].mean()).max()
                eligible += g.spread == 0
                if g.spread == 0 and spread > 0.02:
                    varied += 1
                    assert np.abs(resid[:, c]).max() < 0.5 * spread, (name, skill, c, spread)
    # "most components": more than half of those without a random part (a bound derived from
    # the claim, not today's count)
    assert varied > eligible / 2, (varied, eligible)


def test_features_match_the_meshes(recorded):
    """Features from the recorded clouds agree with the exact part boxes of the meshes (a part
    seen only in part, like a cup's inside, is off by up to ~2 cm)."""
    errors = {}
    for task, _, demo in _all_demos(recorded):
        models = {slot: c.build() for slot, c in task.object_sets[demo.object_set].items()}
        for skill in task.skills:
            f = skill_features(demo, skill)
            s = demo.segments[skill][0]
            for slot, model in models.items():
                T = xyzwxyz_to_poses(demo.objects[slot].pose[s:s + 1])[0]
                for i, part in enumerate(model.part_names):
                    verts = np.asarray(model.mesh.vertices)[
                        np.unique(model.mesh.faces[model.face_part == i])]
                    world = verts @ T[:3, :3].T + T[:3, 3]
                    lo, hi = world.min(0), world.max(0)
                    key = (task.name, skill, demo.object_set, slot, part)
                    errors[key] = max(np.abs(f.abs_pos(slot, part) - (lo + hi) / 2).max(),
                                      np.abs(f.len(slot, part) - (hi - lo)).max() / 2)
    values = np.array(list(errors.values()))
    worst = max(errors, key=errors.get)
    assert np.median(values) < 0.004, np.median(values)
    assert np.quantile(values, 0.9) < 0.01, np.quantile(values, 0.9)
    assert values.max() < 0.025, (worst, errors[worst])


def test_grasped_object_moves_with_the_hand(recorded):
    for task, _, demo in _all_demos(recorded):
        hand = xyzwxyz_to_poses(np.concatenate([demo.hand_pos, demo.hand_quat], axis=1))
        held = xyzwxyz_to_poses(demo.objects["o1"].pose)
        grasp = np.linalg.inv(hand) @ held
        np.testing.assert_allclose(grasp, np.repeat(grasp[:1], len(grasp), axis=0), atol=1e-6)
        change = np.abs(held[-1] - held[0]).max()  # it moved (translation or rotation)
        assert change > 0.04, (task.name, change)


def test_other_objects_move_only_when_pushed(recorded):
    for task, _, demo in _all_demos(recorded):
        for slot in ("o2", "o3"):
            p = demo.objects[slot].pose
            moved = np.abs(p - p[0]).max(axis=0)
            if task.name == "push" and slot == "o2":
                s, e = demo.segments["push"]
                assert np.all(np.diff(p[:, 0]) >= -1e-12)  # pushed forward only
                assert p[e, 0] - p[s, 0] > 0.02 and np.abs(p[:s + 1] - p[0]).max() == 0
                assert moved[1:].max() == 0
            else:
                assert moved.max() == 0, (task.name, slot)


def test_clouds_have_every_part_with_unit_normals(recorded):
    for _, _, demo in _all_demos(recorded):
        for slot, obj in demo.objects.items():
            counts = np.bincount(obj.gt_part, minlength=len(obj.part_names))
            assert counts.min() >= 3, (slot, obj.name, counts)
            np.testing.assert_allclose(np.linalg.norm(obj.normals, axis=1), 1.0, atol=1e-9)
            assert len(obj.points) == len(obj.gt_part) == len(obj.normals)


def test_demos_pass_their_success_check(recorded):
    for task, _, demo in _all_demos(recorded):
        verdict = check_demo(task, demo)
        assert verdict.ok, (task.name, demo.object_set, verdict.details)


def test_success_check_rejects_a_demo_that_did_nothing(recorded):
    for task, _, demo in _all_demos(recorded):
        frozen = {slot: np.repeat(o.pose[:1], len(o.pose), axis=0)
                  for slot, o in demo.objects.items()}
        for slot, o in demo.objects.items():
            o.pose, frozen[slot] = frozen[slot], o.pose
        try:
            assert not check_demo(task, demo).ok, task.name
        finally:
            for slot, o in demo.objects.items():
                o.pose = frozen[slot]


def test_attrs_record_rules_sets_and_goals(recorded):
    for name, data in recorded.items():
        task = get_task(name)
        assert set(data.attrs["rules"]) == set(task.skills)
        assert len(data.attrs["object_sets"]) == 3
        assert len(data.attrs["demos"]) == len(data.demos)
        for info, demo in zip(data.attrs["demos"], data.demos, strict=True):
            for skill, g in info["goals"].items():
                s, e = demo.segments[skill]
                np.testing.assert_allclose(g["demonstrated"], demo.hand_pos[e] - demo.hand_pos[s])
        q = quat_to_matrix(data.demos[0].hand_quat[:1])
        assert q.shape == (1, 3, 3)
    assert DemonstratorConfig().rate_hz >= 30


# --------------------------------------------------------------------------------------------
# what part extraction needs from the demonstrations (skillprior.perception)
# --------------------------------------------------------------------------------------------


def test_thin_parts_have_edge_normals(recorded):
    """The knife's cutting edge faces down and the screwdriver's tip end forward, as the faces
    of the paper's extruded models did (the fused clouds only have the sheet's own normals)."""
    for name, part in (("cut", "blade"), ("push", "tip")):
        for demo in recorded[name].demos:
            tool = demo.objects["o1"]
            e = edge_normals(tool.points)
            on = (tool.gt_part == tool.part_names.index(part)) & (np.abs(e).sum(1) > 0)
            if name == "cut":  # standing on its edge at z = 0, tip at +x
                # off the tip (e_x < 0.5) and facing down: e_z < -0.85 (-0.87 allows e_x = 0.5,
                # where the edge curves up to the tip). Measured on seed 0's demos and set 2's of
                # seeds 1-4 and 11: e_z <= -0.876; 4-11 points on set 2's small knife, 11-20 on
                # the others
                low = on & (tool.points[:, 2] < 0.002) & (e[:, 0] < 0.5)
                assert low.sum() >= 3 and np.all(e[low, 2] < -0.85), (demo.object_set, low.sum())
                assert not np.any(tool.normals[low, 2] < -0.5)  # the model's own normals: across
            else:  # lying along x, tip at +x
                assert on.sum() >= 3 and np.all(e[on, 0] > 0.9), demo.object_set


def test_pour_ends_close_to_the_rim(recorded):
    """The bottle's opening passes within the paper's 2 cm of the bowl's rim, its normal
    opposing the rim's top (the interaction the part extraction looks for)."""
    for demo in recorded["pour"].demos:
        bottle, bowl = demo.objects["o1"], demo.objects["o2"]
        T_b, T_w = (xyzwxyz_to_poses(o.pose[-1:])[0] for o in (bottle, bowl))
        mouth = bottle.points[bottle.gt_part == bottle.part_names.index("opening")]
        rim = bowl.points[bowl.gt_part == bowl.part_names.index("rim")]
        mouth, rim = mouth @ T_b[:3, :3].T + T_b[:3, 3], rim @ T_w[:3, :3].T + T_w[:3, 3]
        gap = np.min(np.linalg.norm(mouth[:, None] - rim[None], axis=2))
        assert gap < 0.02, (demo.object_set, gap)
        facing = T_b[:3, :3] @ np.array([0.0, 0.0, 1.0])
        assert facing[2] < -0.5 and facing[1] > 0.5  # towards +y and down: over the bowl


def test_relevant_objects_interact_and_distractors_do_not(recorded):
    """Every object a rule names interacts (with another object or the table) on an affordance
    part the rule names; no distractor interacts (the table under every object is its resting
    support)."""
    for name, data in recorded.items():
        task = get_task(name)
        env = environment_clouds(data.attrs["environment"])
        named: dict[str, set[str]] = {}
        for rel in task.relevance().values():
            for terms in rel.values():
                for t in terms:
                    named.setdefault(t["object"], set()).add(t["part"])
        for demo in data.demos:
            objects = {k: {"points": o.points, "normals": o.normals, "pose": o.pose,
                           "gt_part": o.gt_part} for k, o in demo.objects.items()}
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", PerceptionWarning)
                parts = extract_parts(objects, demo.time, mode="oracle_interacting",
                                      environment=env)
            for slot, ps in parts.items():
                o = demo.objects[slot]
                if slot not in named:
                    assert not ps.interacted, (name, demo.object_set, slot, ps.interacts_with)
                    continue
                names = task.task_part_names[slot]
                ids = [names.index(p) - 1 for p in named[slot] if p != WHOLE]
                assert ids, (name, slot, "names only the whole")
                aff = task.affordance_labels(slot, o.part_names, o.gt_part)
                on_rule = ps.interacting & np.isin(aff, ids)
                assert ps.interacted and on_rule.any(), (name, demo.object_set, slot)

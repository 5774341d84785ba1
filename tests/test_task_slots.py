"""Any number of object sets and slots: a two-set, two-slot task and a four-slot task through
the feature layout (names, scene features against part boxes computed here, the rule's skill),
the executor's object draws and a real demonstration's file and features."""

from __future__ import annotations

import numpy as np
import pytest
from plugin_modules import toy_tasks

from skillprior.data import read_task, write_task
from skillprior.data.affordance import LabelledCloud
from skillprior.names import KINDS, feature_name, slot_names
from skillprior.sim.execute.controls import feature_names_of, rule_skill
from skillprior.sim.execute.executor import draw_objects
from skillprior.sim.tasks import ObjectChoice, ObjectSet, get_task, registry, resolve_task
from skillprior.skill.plan import scene_features


@pytest.fixture(autouse=True)
def _fresh_registry(monkeypatch):
    monkeypatch.setattr(registry, "_RESOLVED", {})


@pytest.fixture
def toys(tmp_path, monkeypatch):
    module, _, _ = toy_tasks(tmp_path, monkeypatch)
    return resolve_task(f"{module}:PairTask")(), resolve_task(f"{module}:CrowdTask")()


def test_object_sets_hold_any_number_of_slots():
    a, b = ObjectChoice("cup", "grasped"), ObjectChoice("large_can", "target")
    assert ObjectSet(a).slots == ("o1",)
    assert ObjectSet(a, b).items() == [("o1", a), ("o2", b)]
    by_slot = ObjectSet(o2=b, o1=a, o4=b, o3=a)
    assert by_slot.slots == slot_names(4) and by_slot.o4 is b and by_slot.o3 is a
    assert ObjectSet(a, o2=b) == ObjectSet(a, b) != ObjectSet(b, a)
    assert ObjectSet(a, b).replace(o2=a) == ObjectSet(a, a)
    with pytest.raises(AttributeError, match="no slot 'o3'"):
        _ = ObjectSet(a, b).o3
    with pytest.raises(ValueError, match="slot o1 given twice"):
        ObjectSet(a, o1=b)
    with pytest.raises(ValueError, match="expected 'o<k>'"):
        ObjectSet(a, held=b)


def test_the_toys_declare_their_slots(toys):
    pair, crowd = toys
    assert pair.slots == ("o1", "o2") and len(pair.object_sets) == 2
    assert crowd.slots == ("o1", "o2", "o3", "o4") and len(crowd.object_sets) == 3
    assert pair.task_part_names == {"o1": ("whole", "bottom"), "o2": ("whole", "top")}
    assert crowd.task_part_names["o4"] == ("whole",)


def _expected_names(parts: dict[str, tuple[str, ...]]) -> list[str]:
    return [feature_name(kind, k + 1, i + 1, a) for k, slot in enumerate(parts)
            for i in range(len(parts[slot])) for kind in KINDS for a in "xyz"]


@pytest.mark.parametrize("which", [0, 1])
def test_the_feature_layout_follows_the_task_s_slots(toys, which):
    task = toys[which]
    names = feature_names_of(task)
    assert names == _expected_names(task.task_part_names)
    assert len(names) == 6 * sum(len(p) for p in task.task_part_names.values())
    assert {int(n.split("_")[1][1:]) for n in names} == set(range(1, len(task.slots) + 1))

    rng = np.random.default_rng(4)
    clouds, poses = {}, {}
    for k, slot in enumerate(task.slots):
        n_aff = len(task.task_part_names[slot]) - 1
        pts = rng.normal(size=(60, 3)) * 0.05
        labels = np.where(np.arange(60) < 20, 0, -1) if n_aff else np.full(60, -1)
        clouds[slot] = LabelledCloud(pts, labels, task.task_part_names[slot][1:])
        T = np.eye(4)
        T[:3, 3] = (0.6 + 0.1 * k, -0.1 * k, 0.7)
        poses[slot] = T
    hand = np.array([0.5, 0.0, 0.9])
    values, got = scene_features(hand, clouds, poses)
    assert got == names
    # independent reference: each part's axis-aligned box, centre relative to the hand
    want = []
    for slot in task.slots:
        world = clouds[slot].points + poses[slot][:3, 3]
        for i in range(len(task.task_part_names[slot])):
            pts = world if i == 0 else world[clouds[slot].labels == i - 1]
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            want += [*((lo + hi) / 2 - hand), *(hi - lo)]
    np.testing.assert_allclose(values, want, atol=1e-12)


def test_the_rule_skill_weights_the_rule_s_features(toys):
    for task in toys:
        skill = rule_skill(task, "place")
        w = skill.weights.numpy()[:, :, 0]
        names = feature_names_of(task)
        # place x = pos(o2.top.x) - pos(o1.bottom.x): o2 part 2, o1 part 2
        assert w[names.index("pos_o2_p2_x"), 0] == 1.0
        assert w[names.index("pos_o1_p2_x"), 0] == -1.0
        assert np.count_nonzero(w) == 6


def test_the_executor_draws_unseen_combinations_of_any_slots(toys):
    pair, crowd = toys
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(40):
        objects, sets = draw_objects(pair, rng)
        assert objects.slots == ("o1", "o2") and len(set(sets)) == 2
        drawn = [getattr(pair.object_sets[k], s) for k, s in zip(sets, objects.slots,
                                                                 strict=True)]
        assert drawn == list(objects)
        seen.add(sets)
    assert seen == {(0, 1), (1, 0)}  # 2 sets × 2 slots, less the two demonstrated
    objects, sets = draw_objects(crowd, rng)
    assert objects.slots == slot_names(4) and len(sets) == 4 and len(set(sets)) > 1


@pytest.mark.parametrize("which", [0, 1])
def test_a_demonstration_of_a_toy_task_has_its_slots_and_features(toys, which, tmp_path):
    from skillprior.learn.task_skills import task_skills
    from skillprior.sim.teach.demonstrator import DemonstratorConfig
    from skillprior.sim.teach.generate import generate_task

    task = toys[which]
    data = generate_task(task, 0, n_per_set=1, object_sets=[1],
                         config=DemonstratorConfig(perceive=False), progress=False)
    path = write_task(tmp_path / f"{task.name}.h5", data)
    back = read_task(path)
    assert back.task == task.name and sorted(back.demos[0].objects) == list(task.slots)
    assert back.attrs["object_sets"][1] == task.object_sets[1].describe()
    skills = task_skills(back, "oracle")
    assert list(skills["place"].feature_names) == feature_names_of(task)
    assert get_task(task.name).slots == task.slots  # the file's name resolves in this process

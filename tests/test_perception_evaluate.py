"""The part-extraction evaluation app on a small task file built from synthetic demos."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from test_perception import place_demo

from skillprior.data import Demo, ObjectTrack, TaskData, read_task, write_task
from skillprior.perception.evaluate import evaluate, evaluate_task, task_files
from skillprior.perception.part_iou import per_part_iou

BOX_PARTS = ["top", "bottom", "side_xpos", "side_xneg", "side_ypos", "side_yneg"]
CUP_PARTS = ["bottom", "side", "top"]


def fake_task(n_demos=3) -> TaskData:
    demos = []
    for i in range(n_demos):
        objs, t = place_demo(seed=i, n_box=900, n_cup=500, hz=30.0)
        tracks = {}
        for key, (name, role, parts) in {"o1": ("cup", "grasped", CUP_PARTS),
                                         "o2": ("box", "target", BOX_PARTS),
                                         "o3": ("far", "distractor", BOX_PARTS)}.items():
            o = objs[name]
            tracks[key] = ObjectTrack(name, role, o["pose"], o["points"], o["normals"],
                                      o["gt_part"], parts)
        hand = objs["cup"]["pose"][:, :3] + [0.0, 0.0, 0.1]
        demos.append(Demo(t, np.zeros((len(t), 8)), hand, np.tile([1.0, 0, 0, 0], (len(t), 1)),
                          tracks, {"place": (0, len(t) - 1)}, 0, "right", i,
                          [f"j{k}" for k in range(8)]))
    return TaskData("place", ["place"], demos, {"place": {"x": [], "y": [], "z": []}}, 0, {})


@pytest.fixture(scope="module")
def task_file(tmp_path_factory):
    return write_task(tmp_path_factory.mktemp("data") / "place.h5", fake_task())


def affordance_by_label(parts: dict[str, dict[str, tuple[str, ...]]]):
    """A hand-built ground truth: slot -> {affordance part: catalogue labels it unites}."""

    def affordance(slot, track):
        names = tuple(parts.get(slot, {}))
        lab = np.full(len(track.gt_part), -1, np.int64)
        for a, labels in enumerate(parts.get(slot, {}).values()):
            for label in labels:
                lab[track.gt_part == list(track.part_names).index(label)] = a
        return lab, names

    return affordance


PLACE = affordance_by_label({"o1": {"bottom": ("bottom",)}, "o2": {"top": ("top",)}})


def test_evaluate_scores_the_affordance_parts_and_draws_them(task_file, tmp_path):
    summary = evaluate(task_file, tmp_path, affordance=PLACE)
    m = summary["tasks"]["place"]
    assert m["n_demos"] == 3
    assert m["scored_objects"] == 6  # 3 demos x (cup, box): fixed by the ground truth
    assert m["mean_part_iou"] > 0.7  # the box top and the cup bottom are found
    assert m["mean_part_precision"] > 0.7 and m["mean_part_recall"] > 0.7
    assert m["missed_objects"] == 0 and m["distractor_parts"] == 0
    assert set(m["per_object"]) == {"o1", "o2"}
    assert set(m["per_object"]["o2"]["parts"]) == {"top"}
    assert 0.0 <= m["mode_parts_fraction"] <= 1.0
    assert (tmp_path / "parts_place.png").stat().st_size > 10_000
    assert summary["per_task"]["place"]["mean_part_iou"] == m["mean_part_iou"]
    assert summary["mean_part_iou"] == pytest.approx(m["mean_part_iou"])
    assert json.loads((tmp_path / "metrics.json").read_text())["mean_part_iou"] == pytest.approx(
        summary["mean_part_iou"])


def test_a_missed_object_counts_zero(task_file):
    """The distractor never interacts: declared an affordance part, it is scored in every demo
    with 0, so the mean falls to exactly 6/9 of the mean without it."""
    data = read_task(task_file)
    base, _, _ = evaluate_task(data, affordance=PLACE)
    with_far = affordance_by_label({"o1": {"bottom": ("bottom",)}, "o2": {"top": ("top",)},
                                    "o3": {"top": ("top",)}})
    m, _, _ = evaluate_task(data, affordance=with_far)
    assert m["scored_objects"] == 9 and m["missed_objects"] == 3
    assert m["per_object"]["o3"]["mean_part_iou"] == 0.0
    assert m["per_object"]["o3"]["parts"]["top"]["found"] == 0.0
    assert m["mean_part_iou"] == pytest.approx(base["mean_part_iou"] * 6 / 9)
    assert m["mean_part_recall"] == pytest.approx(base["mean_part_recall"] * 6 / 9)


def test_a_whole_object_segmentation_scores_low(task_file, monkeypatch):
    """An extractor that returns each object whole as its one part scores |G| / |object| per
    object, computed here independently; far below the real extraction."""
    import skillprior.perception.evaluate as ev

    data = read_task(task_file)
    real = ev.task_parts(data)
    whole = [{k: dataclasses.replace(ps, masks=np.ones((1, ps.n_points), bool))
              for k, ps in demo.items()} for demo in real.matched]
    monkeypatch.setattr(ev, "task_parts", lambda *a, **kw: dataclasses.replace(real,
                                                                                matched=whole))
    m, _, _ = ev.evaluate_task(data, affordance=PLACE)
    expected = np.mean([np.mean(demo.objects[k].gt_part == demo.objects[k].part_names.index(p))
                        for demo in data.demos for k, p in (("o1", "bottom"), ("o2", "top"))])
    assert m["mean_part_iou"] == pytest.approx(expected)
    assert m["mean_part_precision"] == pytest.approx(expected)
    assert m["mean_part_recall"] == pytest.approx(1.0)
    assert m["mean_part_iou"] < 0.3
    assert m["distractor_parts"] == 3  # the distractor's whole "part" in each demo


def test_oracle_mode_is_perfect(task_file, tmp_path):
    s = evaluate(task_file, tmp_path, mode="oracle", affordance=PLACE)
    assert s["mean_part_iou"] == pytest.approx(1.0)
    assert s["mean_part_precision"] == pytest.approx(1.0)
    assert s["mean_part_recall"] == pytest.approx(1.0)


def test_the_task_declares_its_own_ground_truth():
    """Without an explicit ground truth the evaluation takes the task's affordance parts: for
    place, those of :data:`PLACE` (the cup's bottom, the box's top)."""
    from skillprior.perception.evaluate import task_affordance
    from skillprior.sim.tasks import get_task

    task = get_task("place")
    data = fake_task(1)
    aff = task_affordance(task)
    for key, track in data.demos[0].objects.items():
        lab, names = aff(key, track)
        assert lab.shape == track.gt_part.shape
        assert names == tuple(task.affordance_parts.get(key, {}))
        np.testing.assert_array_equal(lab, PLACE(key, track)[0], err_msg=key)


def test_cli_prints_json_last(task_file, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "skillprior.apps.evaluate", f"data={task_file}",
         f"hydra.run.dir={tmp_path}/run"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    last = json.loads(proc.stdout.strip().splitlines()[-1])
    assert {"mean_part_iou", "mean_part_precision", "mean_part_recall", "per_task",
            "mode_parts_fraction", "tasks"} <= set(last)
    assert set(last["per_task"]["place"]) >= {"mean_part_iou", "mean_part_precision",
                                              "mean_part_recall", "scored_objects"}


def test_missing_data_is_reported(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        task_files(tmp_path / "nope.h5")
    with pytest.raises(FileNotFoundError, match=r"no \.h5 task files"):
        task_files(tmp_path)


def test_the_file_environment_is_a_partner(tmp_path):
    """A tilt whose only partner is the table: scored with the file's environment, no parts
    without it."""
    from test_perception_environment import YNEG, tilt_demo

    box_parts = ["top", "bottom", "side_xpos", "side_xneg", "side_ypos", "side_yneg"]
    demos = []
    for i in range(2):
        objs, t = tilt_demo(hz=30.0)
        tracks = {key: ObjectTrack(name, role, objs[name]["pose"], objs[name]["points"],
                                   objs[name]["normals"], objs[name]["gt_part"], box_parts)
                  for key, (name, role) in {"o1": ("box", "grasped"),
                                            "o2": ("far", "distractor")}.items()}
        demos.append(Demo(t, np.zeros((len(t), 8)), objs["box"]["pose"][:, :3] + 0.1,
                          np.tile([1.0, 0, 0, 0], (len(t), 1)), tracks, {"tilt": (0, len(t) - 1)},
                          0, "right", i, [f"j{k}" for k in range(8)]))
    env = {"table": {"shape": "box", "frame": "base_link", "centre": [0.6, 0.0, 0.35],
                     "size": [0.8, 1.2, 0.7], "faces": ["+z", "-x", "+x", "-y", "+y"]}}
    data = TaskData("tilt", ["tilt"], demos, {"tilt": {"x": [], "y": [], "z": []}}, 0,
                    {"environment": env})
    data = read_task(write_task(tmp_path / "tilt.h5", data))
    supporting = affordance_by_label({"o1": {"supporting": ("side_yneg",)}})
    with_env, matched, _ = evaluate_task(data, affordance=supporting)
    assert with_env["environment"] == ["table"]
    assert with_env["mean_part_iou"] > 0.8 and with_env["scored_objects"] == 2
    assert matched[0]["o1"].interacts_with == ("table",)
    assert per_part_iou(matched[0]["o1"].masks, data.demos[0].objects["o1"].gt_part,
                        [YNEG])[YNEG] > 0.8
    # without the table nothing interacts: the box is still scored, and its missed part is 0
    without, _, _ = evaluate_task(data, environment=False, affordance=supporting)
    assert without["environment"] == [] and without["scored_objects"] == 2
    assert without["mean_part_iou"] == 0.0 and without["missed_objects"] == 2

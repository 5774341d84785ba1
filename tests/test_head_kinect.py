"""The head Kinect during a demonstration: frames, segmentation, single-view models, tracking.

One real demonstration (place, object set 0: a cup in the hand put on a large can, a knife
beside) is recorded with the teacher's perception on (SAPIEN rendering on lavapipe). The same
teacher's next demonstration and both again with perception off show that the demos are the
same either way: what lets the other tests render without it (conftest's ``rendered_task``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial import cKDTree

from skillprior.data import TaskData, read_task, write_task
from skillprior.data.views import select_inputs
from skillprior.geometry import xyzwxyz_to_poses
from skillprior.perception.tracking import pose_errors
from skillprior.sim.tasks import get_task


@pytest.fixture(scope="module")
def recorded():
    """A place demo perceived in the truth-assisted mode (this module's subject; the default,
    truth-free mode: test_truth_free_perception.py)."""
    import functools

    from skillprior.apps.generate import perceive as truth_free
    from skillprior.sim.teach.demonstrator import Demonstrator, DemonstratorConfig

    perceive = functools.partial(truth_free, use_truth=True)

    task = get_task("place")
    teacher = Demonstrator(task, 0)
    demo, info, _ = teacher.demonstrate(1, perceive)
    plain_teacher = Demonstrator(task, 0, DemonstratorConfig(perceive=False))
    plain, _, _ = plain_teacher.demonstrate(1)
    # a teacher's later demos too (generate_task records several per teacher)
    later = teacher.demonstrate(2, perceive)[0], plain_teacher.demonstrate(2)[0]
    return task, teacher, demo, info, plain, later


def test_frames_are_at_1_hz_and_at_the_segments_ends(recorded):
    _, teacher, demo, info, _, _ = recorded
    index = demo.kinect.frame_index
    T = len(demo.time)
    assert index[0] == 0 and index[-1] == T - 1
    assert set(range(0, T, 30)) <= set(index)
    assert set(index) == set(teacher.kinect_indices(T, demo.segments))
    assert info.perception_s > 0
    # the fitted table is the scene's
    assert np.allclose(demo.kinect.table_plane[:, :3], [0, 0, 1], atol=0.01)
    assert np.allclose(-demo.kinect.table_plane[:, 3], get_task("place").table_z, atol=0.003)


def test_segmentation_of_the_first_frame(recorded):
    """Objects on the table: IoU >= 0.9. The cup in the hand loses the pixels next to the
    fingers to the self filter's 2 px dilation (0.89 when this was written)."""
    _, _, demo, _, _, _ = recorded
    for slot, o in demo.objects.items():
        seen = o.perceived
        assert seen.visible[0] > 200
        assert seen.iou[0] >= (0.9 if slot != "o1" else 0.85), (slot, seen.iou)


def test_single_view_models_lie_on_the_objects(recorded):
    """Each model, in the object's frame, lies on the object: near the fused 4-view model (the
    reference, from perfect segmentation), and its bottom reaches the object's bottom."""
    _, teacher, demo, _, _, _ = recorded
    for slot, o in demo.objects.items():
        seen = o.perceived
        d = cKDTree(o.points).query(seen.model_points)[0]
        assert np.percentile(d, 90) < 0.01, (slot, np.percentile(d, [50, 90]))
        bottom = seen.model_points[seen.model_kind == 2, 2]
        lowest = teacher.models[slot].mesh.vertices[:, 2].min()
        if slot != "o1":  # o1's model frame is its capture pose: upright on the table too
            assert np.median(bottom) == pytest.approx(lowest, abs=0.005)
        assert (seen.model_gt_part >= 0).all()
        assert np.allclose(np.linalg.norm(seen.model_normals, axis=1), 1.0)


def test_tracked_poses(recorded):
    _, _, demo, _, _, _ = recorded
    k = demo.kinect.frame_index
    # the held object moves with the hand from its grasp: the true pose (forward kinematics)
    o1 = demo.objects["o1"]
    mm, deg = pose_errors(xyzwxyz_to_poses(o1.perceived.pose), xyzwxyz_to_poses(o1.pose))
    assert mm.max() < 1e-6 and deg.max() < 1e-4
    # the others: tracked where seen, within the bounds (5 mm, 3°) at the median
    errs = []
    for slot in ("o2", "o3"):
        o = demo.objects[slot]
        mm, deg = pose_errors(xyzwxyz_to_poses(o.perceived.frame_pose),
                              xyzwxyz_to_poses(o.pose[k]))
        seen = o.perceived.lost == 0
        assert seen[0]
        errs.append((mm[seen], deg[seen]))
        assert o.perceived.pose.shape == o.pose.shape
    mm = np.concatenate([e[0] for e in errs])
    deg = np.concatenate([e[1] for e in errs])
    assert np.median(mm) <= 5 and np.median(deg) <= 3, (mm, deg)


def _fields(obj, leave_out: str) -> dict:
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if f.name != leave_out}


def _assert_same_but_perception(demo, plain):
    """Every field of the two demos equal (arrays exactly), the perception records aside."""
    assert plain.kinect is None and all(o.perceived is None for o in plain.objects.values())
    a, b = _fields(demo, "kinect"), _fields(plain, "kinect")
    assert a.keys() == b.keys() and a.pop("objects").keys() == b.pop("objects").keys()
    for key, value in a.items():
        assert np.array_equal(value, b[key]) if isinstance(value, np.ndarray) \
            else value == b[key], key
    for slot in demo.objects:
        a, b = _fields(demo.objects[slot], "perceived"), _fields(plain.objects[slot], "perceived")
        for key, value in a.items():
            assert np.array_equal(value, b[key]) if isinstance(value, np.ndarray) \
                else value == b[key], (slot, key)


def test_the_demo_is_the_same_without_perception(recorded):
    _, _, demo, _, plain, (later, later_plain) = recorded
    assert demo.objects["o1"].perceived is not None and later.kinect is not None
    _assert_same_but_perception(demo, plain)
    _assert_same_but_perception(later, later_plain)
    assert not np.array_equal(later.objects["o2"].pose, demo.objects["o2"].pose)  # another demo


def test_the_file_holds_it_and_inputs_can_be_chosen(recorded, tmp_path):
    task, _, demo, _, plain, _ = recorded
    data = TaskData(task=task.name, skills=list(task.skills), demos=[demo],
                    relevance=task.relevance(), seed=0)
    back = read_task(write_task(tmp_path / "place.h5", data))
    o2 = back.demos[0].objects["o2"]
    assert np.array_equal(o2.perceived.frame_pose, demo.objects["o2"].perceived.frame_pose)
    assert back.demos[0].kinect.settings["noise"]["axial_c1"] == 0.0019
    sv = select_inputs(back)
    assert np.array_equal(sv.demos[0].objects["o2"].points, o2.perceived.model_points)
    assert np.array_equal(sv.demos[0].objects["o2"].pose, o2.perceived.pose)
    mixed = select_inputs(back, model="fused", poses="tracked")
    assert np.array_equal(mixed.demos[0].objects["o2"].points, o2.points)
    assert select_inputs(back, model="fused", poses="true") is back
    bare = TaskData(task=task.name, skills=list(task.skills), demos=[plain],
                    relevance=task.relevance(), seed=0)
    with pytest.raises(ValueError, match="no perception records"):
        select_inputs(bare)
    with pytest.raises(ValueError, match="model must be one of"):
        select_inputs(back, model="360")


def test_a_perception_that_rejects_the_demo_draws_another_layout():
    """The demonstrator hands each recorded demo's frames to the perception it is given; a
    DemoError there rejects the layout (counted under its reason) and the next is drawn."""
    from skillprior.apps.generate import perceive
    from skillprior.sim.teach.demonstrator import DemoError, Demonstrator

    seen = []

    def refuse_the_first(demo, frames):
        seen.append(frames)
        if len(seen) == 1:
            raise DemoError("perception", "o1: no segment of it in its model's picture")
        perceive(demo, frames)

    demo, info, frames = Demonstrator(get_task("tilt"), 0).demonstrate(5, refuse_the_first)
    assert len(seen) == 2 and frames is seen[-1]
    assert info.attempts == 2 and info.rejections == {"perception": 1}
    assert demo.kinect is not None and all(o.perceived is not None for o in demo.objects.values())
    assert [t for t, _ in frames.frames] == list(demo.kinect.frame_index)

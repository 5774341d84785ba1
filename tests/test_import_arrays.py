"""skillprior.data.arrays: demonstrations of any robot from plain arrays into a task file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skillprior.data import (
    DatasetError,
    DemoArrays,
    ObjectArrays,
    ObjectModel,
    mesh_model,
    read_task,
    task_from_arrays,
    write_task,
)

RNG = np.random.default_rng(7)
CUBE = RNG.uniform(-0.03, 0.03, (200, 3))


def _demo(T: int = 90, rate: float = 30.0, yaw_end: float = 0.6, **kw) -> DemoArrays:
    """A hand moving along x at 0.1 m/s while turning about z; a static cube beside it."""
    t = np.arange(T) / rate
    hand = np.stack([0.4 + 0.1 * t, np.zeros(T), np.full(T, 0.9)], 1)
    quat = Rotation.from_euler("z", np.linspace(0, yaw_end, T)[:, None]).as_quat()  # xyzw
    cube = ObjectArrays("cube", [0.6, 0.1, 0.73], [0, 0, 0, 1.0], ObjectModel(CUBE), "target")
    args = {"time": t, "hand_pos": hand, "hand_quat": quat, "objects": [cube],
            "segments": {"reach": (0, T // 2), "push": (T // 2, T - 1)}} | kw
    return DemoArrays(**args)


def _task(demos, **kw):
    return task_from_arrays("mine", ["reach", "push"], demos, **({"quat_order": "xyzw"} | kw))


def test_quaternion_order_is_explicit_and_both_orders_give_the_same_rotation(tmp_path: Path):
    d = _demo()
    q_xyzw = np.asarray(d.hand_quat)
    a = _task([d], quat_order="xyzw")
    d_wxyz = _demo(hand_quat=np.concatenate([q_xyzw[:, 3:], q_xyzw[:, :3]], 1),
                   objects=[ObjectArrays("cube", [0.6, 0.1, 0.73], [1.0, 0, 0, 0],
                                         ObjectModel(CUBE), "target")])
    b = _task([d_wxyz], quat_order="wxyz")
    back = read_task(write_task(tmp_path / "a.h5", a))
    stored = back.demos[0].hand_quat  # wxyz in the file
    expect = Rotation.from_quat(q_xyzw).as_matrix()
    got = Rotation.from_quat(np.concatenate([stored[:, 1:], stored[:, :1]], 1)).as_matrix()
    assert np.allclose(got, expect, atol=1e-12)
    assert np.allclose(b.demos[0].hand_quat, a.demos[0].hand_quat, atol=1e-15)
    assert np.allclose(b.demos[0].objects["o1"].pose, a.demos[0].objects["o1"].pose)
    with pytest.raises(TypeError):
        task_from_arrays("mine", ["reach", "push"], [d])  # no default order


def test_a_recording_at_or_above_30_hz_is_kept_sample_for_sample():
    t = np.cumsum(np.r_[0.0, RNG.uniform(1 / 60, 1 / 31, 79)])  # uneven, always >= 31 Hz
    d = _demo(T=80, time=t)
    demo = _task([d]).demos[0]
    assert np.array_equal(demo.time, t)
    assert np.array_equal(demo.hand_pos, d.hand_pos)
    assert demo.segments == {"reach": (0, 40), "push": (40, 79)}
    assert _task([d]).attrs["import"]["resampled"] == {}


def test_a_slow_recording_is_resampled_at_30_hz_and_its_segments_follow_by_time():
    d = _demo(T=21, rate=5.0, yaw_end=0.8)  # 4 s at 5 Hz
    demo = _task([d]).demos[0]
    assert len(demo.time) == 121 and np.allclose(np.diff(demo.time), 1 / 30)
    assert demo.time[0] == 0.0 and demo.time[-1] == pytest.approx(4.0)
    # linear interpolation of a linear path is the path itself
    assert np.allclose(demo.hand_pos[:, 0], 0.4 + 0.1 * demo.time, atol=1e-12)
    # slerp of a constant-rate yaw is the yaw at that time (0.8 rad over 4 s)
    yaw = Rotation.from_quat(np.concatenate([demo.hand_quat[:, 1:], demo.hand_quat[:, :1]], 1)
                             ).as_euler("xyz")[:, 2]
    assert np.allclose(yaw, 0.2 * demo.time, atol=1e-9)
    # sample 10 of 21 (t = 2 s) becomes sample 60 of 121
    assert demo.segments == {"reach": (0, 60), "push": (60, 120)}
    info = _task([d]).attrs["import"]["resampled"]["demo_0"]
    assert info == {"samples": 21, "rate_hz": pytest.approx(5.0)}


def test_segments_in_seconds_go_to_the_nearest_sample():
    d = _demo(T=90, segments={"reach": (0.0, 1.49), "push": (1.52, 2.9)})
    demo = _task([d], segment_unit="seconds").demos[0]
    assert demo.segments == {"reach": (0, 45), "push": (46, 87)}  # 1.49 s * 30 = 44.7 -> 45


def test_models_from_a_mesh_a_cloud_without_normals_or_none(tmp_path: Path):
    v = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], float)
    square = mesh_model(v, [[0, 1, 2], [0, 2, 3]], n_points=500, face_labels=[0, 1],
                        part_names=["a", "b"])
    assert square.points.shape == (500, 3) and np.all(square.points[:, 2] == 0)
    assert np.all((square.points[:, :2] >= 0) & (square.points[:, :2] <= 0.1))
    assert np.allclose(square.normals, [0, 0, 1])  # counter-clockwise seen from +z
    below = square.points[:, 1] <= square.points[:, 0]  # face 0 is the triangle below y = x
    assert np.array_equal(square.labels == 0, below)
    sphere = RNG.normal(size=(400, 3))
    sphere = 0.05 * sphere / np.linalg.norm(sphere, axis=1, keepdims=True)
    objs = [ObjectArrays("plate", [0.5, 0, 0.7], [0, 0, 0, 1.0], square),
            ObjectArrays("ball", [0.6, 0, 0.75], [0, 0, 0, 1.0], ObjectModel(sphere)),
            ObjectArrays("marker", [0.7, 0, 0.7], [0, 0, 0, 1.0], None)]
    back = read_task(write_task(tmp_path / "m.h5", _task([_demo(objects=objs)])))
    o = back.demos[0].objects
    assert o["o1"].part_names == ["a", "b"] and np.array_equal(o["o1"].gt_part, square.labels)
    outward = np.einsum("pi,pi->p", o["o2"].normals, sphere / 0.05)
    assert np.all(outward > 0.95)  # estimated normals of a sphere point away from its centre
    assert np.array_equal(o["o3"].points, [[0.0, 0.0, 0.0]]) and o["o3"].part_names == []
    assert np.all(o["o2"].gt_part == -1)


@pytest.mark.parametrize("n_joints", [0, 6])
def test_joints_of_any_robot_or_none(tmp_path: Path, n_joints: int):
    names = [f"arm_{j}" for j in range(n_joints)]
    joints = RNG.normal(size=(90, n_joints)) if n_joints else None
    back = read_task(write_task(tmp_path / "j.h5",
                                _task([_demo(joints=joints, joint_names=names)])))
    assert back.demos[0].joint_names == names
    assert back.demos[0].joint_pos.shape == (90, n_joints)


def _nan_pose(d):
    d.objects[0].position = np.tile([0.6, 0.1, 0.73], (90, 1))
    d.objects[0].position[17, 1] = np.nan


def _zero_quat(d):
    d.hand_quat = np.array(d.hand_quat)
    d.hand_quat[5] = 0.0


def _time_back(d):
    d.time = np.array(d.time)
    d.time[30] = d.time[29]


def _short(d):
    d.segments = {"reach": (0, 45), "push": (45, 120)}


BAD = {
    "nan_in_pose": (_nan_pose, "demo 1 object o1 (cube) position has 1 non-finite values "
                               "(first nan at index (17, 1))"),
    "quat_norm_0": (_zero_quat, "demo 1 hand_quat has 1 quaternions of norm 0 (first at row "
                                "5), which are no rotation"),
    "time_not_increasing": (_time_back, "demo 1 time is not increasing: time[30] = "),
    "demo_shorter_than_segment": (_short, "demo 1 segments segment 'push' = (45, 120) samples "
                                          "ends after the demo's last sample 89 (the demo has "
                                          "90 samples)"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_named_and_nothing_is_written(tmp_path: Path, case: str):
    spoil, message = BAD[case]
    bad = _demo()
    spoil(bad)
    with pytest.raises(DatasetError) as err:
        write_task(tmp_path / "x.h5", _task([_demo(), bad], source="lab"))
    assert str(err.value).startswith(f"lab: {message}")
    assert list(tmp_path.iterdir()) == []


def test_every_problem_is_listed():
    bad = _demo()
    _nan_pose(bad)
    _zero_quat(bad)
    with pytest.raises(DatasetError) as err:
        _task([bad])
    assert len(err.value.problems) == 2
    assert str(err.value).startswith("2 problems:\n  arrays: demo 0 hand_quat")


def test_the_documented_example_runs(tmp_path: Path, monkeypatch, capsys):
    import re

    doc = (Path(__file__).parents[1] / "docs" / "demonstrations.md").read_text()
    code = re.findall(r"```python\n(.*?)```", doc, re.S)[0]
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/demonstrations.md", "exec"), {})
    printed = capsys.readouterr().out.strip()
    assert printed == re.search(r"print\(.*\)\s+# (.*)", code).group(1)
    assert read_task(tmp_path / "push_box.h5").demos[4].joint_names[-1] == "arm_5"

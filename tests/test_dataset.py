"""Tests of the task file (skillprior.data: its types, checks and HDF5 I/O)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from contextlib import suppress
from pathlib import Path

import h5py
import numpy as np
import pytest

from skillprior.data import (
    DatasetError,
    Demo,
    ObjectTrack,
    TaskData,
    checks,
    read_task,
    validate,
    write_task,
)
from skillprior.data import hdf5 as ds

JOINTS = ["torso_lift_joint", "r_shoulder_pan_joint", "r_shoulder_lift_joint",
          "r_upper_arm_roll_joint", "r_elbow_flex_joint", "r_forearm_roll_joint",
          "r_wrist_flex_joint", "r_wrist_roll_joint"]


def _unit(a: np.ndarray) -> np.ndarray:
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def _object(rng: np.random.Generator, name: str, role: str, T: int, P: int) -> ObjectTrack:
    pose = np.concatenate([rng.normal(size=(T, 3)), _unit(rng.normal(size=(T, 4)))], axis=1)
    parts = ["top", "side", "bottom"]
    return ObjectTrack(name=name, role=role, pose=pose, points=rng.normal(size=(P, 3)),
                       normals=_unit(rng.normal(size=(P, 3))),
                       gt_part=rng.integers(-1, len(parts), size=P), part_names=parts)


def make_task(seed: int = 0, n_demos: int = 3) -> TaskData:
    """A synthetic cut task: random values, valid layout, 2 skills, 3 objects."""
    rng = np.random.default_rng(seed)
    demos = []
    for i in range(n_demos):
        T = 150 + 10 * i
        time = 0.25 + np.concatenate([[0.0], np.cumsum(rng.uniform(1 / 40, 1 / 30, T - 1))])
        objects = {"o1": _object(rng, "knife", "grasped", T, 700),  # >= 1024 elements: gzip
                   "o2": _object(rng, "banana", "target", T, 40),
                   "o3": _object(rng, "cup", "distractor", T, 25)}
        demos.append(Demo(time=time, joint_pos=rng.normal(size=(T, 8)),
                          hand_pos=rng.normal(size=(T, 3)),
                          hand_quat=_unit(rng.normal(size=(T, 4))), objects=objects,
                          segments={"cut_prep": (0, 80), "cut": (80, T - 1)},
                          object_set=i % 2, arm="right" if i % 2 == 0 else "left",
                          seed=1000 + i, joint_names=list(JOINTS)))
    relevance = {
        "cut_prep": {"x": [{"object": "o2", "part": "top", "kind": "pos", "axis": "x",
                            "coef": 1.0}],
                     "z": [{"object": "o2", "part": "top", "kind": "pos", "axis": "z",
                            "coef": 1.0},
                           {"object": "o1", "part": "side", "kind": "len", "axis": "z",
                            "coef": -0.5}]},
        "cut": {"z": [{"object": "o2", "part": "bottom", "kind": "pos", "axis": "z",
                       "coef": 0.1 + 0.2}]},
    }
    return TaskData(task="cut", skills=["cut_prep", "cut"], demos=demos, relevance=relevance,
                    seed=seed, attrs={"rate_hz": 30.0, "table": [1.2, 0.8], "noise": None,
                                      "name": "ünïcode"})


def assert_arrays_equal(a: np.ndarray, b: np.ndarray) -> None:
    assert isinstance(b, np.ndarray)
    assert a.dtype == b.dtype and a.shape == b.shape
    assert np.array_equal(a, b)  # bitwise for finite values


def assert_task_equal(a: TaskData, b: TaskData) -> None:
    assert (a.task, a.skills, a.seed, a.relevance) == (b.task, b.skills, b.seed, b.relevance)
    assert {k: v for k, v in b.attrs.items() if k != "package_versions"} == a.attrs
    assert len(a.demos) == len(b.demos)
    for da, db in zip(a.demos, b.demos, strict=True):
        for key in ("time", "joint_pos", "hand_pos", "hand_quat"):
            assert_arrays_equal(getattr(da, key), getattr(db, key))
        assert (da.segments, da.object_set, da.arm, da.seed, da.joint_names) == (
            db.segments, db.object_set, db.arm, db.seed, db.joint_names)
        assert all(isinstance(v, tuple) for v in db.segments.values())
        assert list(da.objects) == list(db.objects)
        for oa, ob in zip(da.objects.values(), db.objects.values(), strict=True):
            assert (oa.name, oa.role, oa.part_names) == (ob.name, ob.role, ob.part_names)
            for key in ("pose", "points", "normals", "gt_part"):
                assert_arrays_equal(getattr(oa, key), getattr(ob, key))


@pytest.fixture
def task() -> TaskData:
    return make_task()


@pytest.fixture
def good(tmp_path: Path, task: TaskData) -> Path:
    return write_task(tmp_path / "demos.h5", task)


# --------------------------------------------------------------------------------------------
# round trip, determinism


def test_round_trip(tmp_path: Path, task: TaskData):
    path = write_task(tmp_path / "sub" / "cut.h5", task)
    assert path == tmp_path / "sub" / "cut.h5" and validate(path) == []
    back = read_task(path)
    assert_task_equal(task, back)
    assert back.demos[0].time.dtype == np.float64 and back.demos[0].objects["o1"].gt_part.dtype \
        == np.int64
    versions = back.attrs["package_versions"]
    for pkg in ("numpy", "h5py", "torch", "hdf5", "python"):
        assert pkg in versions
    assert versions["numpy"] == np.__version__
    # re-writing what was read gives the same again
    again = read_task(write_task(tmp_path / "again.h5", back))
    assert_task_equal(task, again)


def test_layout(good: Path, task: TaskData):
    with h5py.File(good, "r") as f:
        g = f["data"]
        assert g.attrs["format"] == ds.FORMAT and g.attrs["format_version"] == ds.FORMAT_VERSION
        assert g.attrs["task"] == "cut" and json.loads(g.attrs["skills"]) == task.skills
        assert json.loads(g.attrs["relevance"]) == task.relevance
        assert g.attrs["num_demos"] == 3
        assert g.attrs["total"] == sum(len(d.time) for d in task.demos)
        assert sorted(g) == ["demo_0", "demo_1", "demo_2"]
        d = g["demo_1"]
        assert set(d) == {"time", "joint_pos", "hand_pos", "hand_quat", "objects"}
        assert d.attrs["num_samples"] == 160 and d.attrs["arm"] == "left"
        assert json.loads(d.attrs["segments"]) == {"cut_prep": [0, 80], "cut": [80, 159]}
        assert json.loads(d.attrs["joint_names"]) == JOINTS
        assert list(d["objects"]) == ["o1", "o2", "o3"]
        o = d["objects/o1"]
        assert o.attrs["name"] == "knife" and o.attrs["role"] == "grasped"
        assert json.loads(o.attrs["part_names"]) == ["top", "side", "bottom"]
        assert o["points"].compression == "gzip" and o["pose"].dtype == np.float64
        assert o["gt_part"].dtype == np.int64 and d["time"].shape == (160,)


def test_coerces_dtypes(tmp_path: Path, task: TaskData):
    d = task.demos[0]
    d.hand_pos = d.hand_pos.astype(np.float32)
    d.objects["o2"].gt_part = d.objects["o2"].gt_part.astype(np.int16)
    d.segments = {"cut_prep": [np.int64(0), 80], "cut": (80, np.int32(149))}
    d.seed = np.int64(7)
    back = read_task(write_task(tmp_path / "t.h5", task))
    assert back.demos[0].hand_pos.dtype == np.float64
    assert np.array_equal(back.demos[0].hand_pos, d.hand_pos.astype(np.float64))
    assert back.demos[0].objects["o2"].gt_part.dtype == np.int64
    assert back.demos[0].segments == {"cut_prep": (0, 80), "cut": (80, 149)}
    assert back.demos[0].seed == 7 and type(back.demos[0].seed) is int


def _arrays(path: Path) -> dict[str, np.ndarray]:
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda k, v: out.__setitem__(k, v[()]) if isinstance(v, h5py.Dataset)
                     else None)
    return out


def test_deterministic(tmp_path: Path):
    a = write_task(tmp_path / "a.h5", make_task(3))
    time.sleep(1.1)  # HDF5 time stamps have a resolution of 1 s
    b = write_task(tmp_path / "b.h5", make_task(3))
    xa, xb = _arrays(a), _arrays(b)
    assert list(xa) == list(xb) and len(xa) == 3 * (4 + 3 * 4)
    for k in xa:
        assert xa[k].dtype == xb[k].dtype and np.array_equal(xa[k], xb[k]), k
    assert a.read_bytes() == b.read_bytes()  # no time stamps anywhere
    c = write_task(tmp_path / "c.h5", make_task(4))
    assert not np.array_equal(_arrays(c)["data/demo_0/hand_pos"], xa["data/demo_0/hand_pos"])


# --------------------------------------------------------------------------------------------
# atomicity


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".tmp"))


def test_crash_mid_write_keeps_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    path = write_task(tmp_path / "demos.h5", make_task(0))
    before = path.read_bytes()
    calls = []
    real = ds._write_demo

    def crashing(g, d):
        calls.append(1)
        if len(calls) == 2:  # part of the file is written by now
            raise RuntimeError("simulated crash")
        real(g, d)

    monkeypatch.setattr(ds, "_write_demo", crashing)
    with pytest.raises(RuntimeError, match="simulated crash"):
        write_task(path, make_task(1))
    assert len(calls) == 2
    assert path.read_bytes() == before and validate(path) == []
    assert _leftovers(tmp_path) == [] and sorted(p.name for p in tmp_path.iterdir()) == [
        "demos.h5"]
    # a crash while writing a new file leaves nothing under the final name
    calls.clear()
    with pytest.raises(RuntimeError):
        write_task(tmp_path / "new.h5", make_task(1))
    assert not (tmp_path / "new.h5").exists() and _leftovers(tmp_path) == []


def test_crash_at_replace_keeps_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    path = write_task(tmp_path / "demos.h5", make_task(0))
    before = path.read_bytes()
    seen = []

    def failing_replace(src, dst):
        seen.append(Path(src))
        assert Path(src).parent == path.parent and validate(src) == []  # complete temp file
        raise OSError("simulated crash before rename")

    monkeypatch.setattr(ds.os, "replace", failing_replace)
    with pytest.raises(OSError, match="simulated"):
        write_task(path, make_task(1))
    assert seen and path.read_bytes() == before and _leftovers(tmp_path) == []


def test_invalid_data_not_written(tmp_path: Path, task: TaskData):
    path = write_task(tmp_path / "demos.h5", make_task(5))
    before = path.read_bytes()
    task.demos[1].hand_pos = task.demos[1].hand_pos[:, :2]
    with pytest.raises(DatasetError) as e:
        write_task(path, task)
    assert str(e.value) == (f"{path}: data/demo_1/hand_pos has shape (160, 2), expected (T, 3)")
    assert path.read_bytes() == before and _leftovers(tmp_path) == []


# --------------------------------------------------------------------------------------------
# validation of values: the same defect caught in memory (write_task) and in a file (validate)


def _set(key: str, fn):
    """A file edit replacing dataset ``key`` by ``fn(old array)``."""
    def edit(f: h5py.File):
        a = fn(f[key][()])
        del f[key]
        f.create_dataset(key, data=a)
    return edit


def _attr(key: str, name: str, fn):
    def edit(f: h5py.File):
        f[key].attrs[name] = fn(f[key].attrs[name])
    return edit


def _seg(fn):
    return _attr("data/demo_2", "segments", lambda s: json.dumps(fn(json.loads(s))))


def _time_dup(t):
    t = t.copy()
    t[5] = t[4]
    return t


def _scale_row(a, i, s):
    a = a.copy()
    a[i] *= s
    return a


def _nan(a):
    a = a.copy()
    a[2, 3] = np.nan
    return a


def _m_shape(t):
    t.demos[1].hand_pos = t.demos[1].hand_pos[:, :2]


def _m_time_dup(t):
    t.demos[1].time = _time_dup(t.demos[1].time)


def _m_slow(t):
    t.demos[1].time = t.demos[1].time * 2


def _m_quat(t):
    t.demos[1].hand_quat = _scale_row(t.demos[1].hand_quat, 3, 1.1)


def _m_pose_quat(t):
    t.demos[1].objects["o2"].pose = _scale_row(t.demos[1].objects["o2"].pose, 7, 0.5)


def _m_nan(t):
    t.demos[1].joint_pos = _nan(t.demos[1].joint_pos)


def _m_missing(t):
    t.demos[1].hand_quat = None


def _m_segment(t):
    t.demos[2].segments = {"cut_prep": (0, 80), "cut": (80, 170)}


def _m_segment_missing(t):
    t.demos[2].segments = {"cut_prep": (0, 80)}


def _m_arm(t):
    t.demos[1].arm = "middle"


def _m_gt_part(t):
    t.demos[1].objects["o1"].gt_part[10] = 3


def _m_normals(t):
    t.demos[1].objects["o3"].normals = t.demos[1].objects["o3"].normals * 2


def _m_points_shape(t):
    t.demos[1].objects["o3"].points = t.demos[1].objects["o3"].points[:-1]


def _m_relevance(t):
    t.relevance["cut"]["z"][0]["object"] = "o7"


CASES = {
    "shape": (_m_shape, _set("data/demo_1/hand_pos", lambda a: a[:, :2]),
              "data/demo_1/hand_pos has shape (160, 2), expected (T, 3)"),
    "time_not_increasing": (_m_time_dup, _set("data/demo_1/time", _time_dup),
                            "data/demo_1/time is not strictly increasing: time[5]"),
    "below_30hz": (_m_slow, _set("data/demo_1/time", lambda t: 2 * t),
                   "data/demo_1/time is sampled below 30 Hz"),
    "quat_not_unit": (_m_quat, _set("data/demo_1/hand_quat", lambda a: _scale_row(a, 3, 1.1)),
                      "data/demo_1/hand_quat has 1 quaternions that are not unit (first at "
                      "row 3"),
    "pose_quat_not_unit": (_m_pose_quat,
                           _set("data/demo_1/objects/o2/pose", lambda a: _scale_row(a, 7, .5)),
                           "data/demo_1/objects/o2/pose has 1 quaternions (columns 3:7) that "
                           "are not unit (first at row 7"),
    "nan": (_m_nan, _set("data/demo_1/joint_pos", _nan),
            "data/demo_1/joint_pos has 1 non-finite values (first nan at index (2, 3))"),
    "missing_dataset": (_m_missing, lambda f: f["data/demo_1"].__delitem__("hand_quat"),
                        "data/demo_1/hand_quat is missing"),
    "segment_out_of_range": (_m_segment,
                             _seg(lambda s: {**s, "cut": [80, 170]}),
                             "data/demo_2 attribute 'segments' segment 'cut' = (80, 170) is out "
                             "of range (need start <= end within 0 .. 169)"),
    "segment_missing": (_m_segment_missing, _seg(lambda s: {"cut_prep": s["cut_prep"]}),
                        "data/demo_2 attribute 'segments' lacks skills ['cut']"),
    "arm": (_m_arm, _attr("data/demo_1", "arm", lambda a: "middle"),
            "data/demo_1 attribute 'arm' is 'middle', expected one of 'right', 'left'"),
    "gt_part_range": (_m_gt_part,
                      _set("data/demo_1/objects/o1/gt_part", lambda a: np.where(
                          np.arange(len(a)) == 10, 3, a)),
                      "data/demo_1/objects/o1/gt_part has 1 indices outside [-1, 3)"),
    "normals_not_unit": (_m_normals, _set("data/demo_1/objects/o3/normals", lambda a: 2 * a),
                         "data/demo_1/objects/o3/normals has 25 normals that are not unit"),
    "points_shape": (_m_points_shape, _set("data/demo_1/objects/o3/points", lambda a: a[:-1]),
                     "data/demo_1/objects/o3/normals has shape (25, 3), expected (P, 3) with "
                     "P = 24"),
    "relevance_object": (_m_relevance, _attr("data", "relevance", lambda r: r.replace(
                             '"o2", "part": "bottom"', '"o7", "part": "bottom"')),
                         "data attribute 'relevance'['cut']['z'][0] names object 'o7'"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_validation_in_memory(tmp_path: Path, task: TaskData, case: str):
    mutate, _, expected = CASES[case]
    mutate(task)
    path = tmp_path / "demos.h5"
    with pytest.raises(DatasetError) as e:
        write_task(path, task)
    assert f"{path}: {expected}" in str(e.value), str(e.value)
    assert not path.exists() and _leftovers(tmp_path) == []


@pytest.mark.parametrize("case", list(CASES))
def test_validation_in_file(good: Path, case: str):
    _, edit, expected = CASES[case]
    assert validate(good) == []
    with h5py.File(good, "r+") as f:
        edit(f)
    problems = validate(good)
    assert any(p.startswith(f"{good}: {expected}") for p in problems), problems
    with pytest.raises(DatasetError) as e:
        read_task(good)
    assert f"{good}: {expected}" in str(e.value)
    assert e.value.problems == problems


@pytest.mark.parametrize(("key", "expected"), [
    ("data/demo_0/objects/o2/normals", "data/demo_0/objects/o2/normals is missing"),
    ("data/demo_2/objects", "data/demo_2/objects is missing"),
    ("data/demo_1", "data has demos numbered [0, 2], expected [0, 1]"),
    ("data/demo_0/objects/o2", "data/demo_0/objects has objects numbered [1, 3], expected "
                               "[1, 2]"),
])
def test_missing_members(good: Path, key: str, expected: str):
    with h5py.File(good, "r+") as f:
        del f[key]
    assert any(p.startswith(f"{good}: {expected}") for p in validate(good)), validate(good)


@pytest.mark.parametrize("key", ["data/demo_1/kinect", "data/demo_0/objects/o2/perceived"])
def test_optional_member_that_is_not_a_group(good: Path, key: str):
    """A demo's kinect and an object's perceived are optional groups: absent is fine, a dataset
    in their place is named."""
    assert not any("is not a group" in p for p in validate(good))
    with h5py.File(good, "r+") as f:
        f[key] = np.zeros(3)
    assert any(p.startswith(f"{good}: {key} is not a group") for p in validate(good)), \
        validate(good)


@pytest.mark.parametrize(("key", "name"), [
    ("data", "task"), ("data", "relevance"), ("data", "seed"), ("data", "skills"),
    ("data/demo_1", "segments"), ("data/demo_1", "arm"), ("data/demo_1", "joint_names"),
    ("data/demo_1", "num_samples"), ("data/demo_1/objects/o3", "part_names"),
    ("data/demo_1/objects/o3", "name"),
])
def test_missing_attributes(good: Path, key: str, name: str):
    with h5py.File(good, "r+") as f:
        del f[key].attrs[name]
    assert f"{good}: {key} attribute {name!r} is missing" in validate(good)
    with pytest.raises(DatasetError, match="is missing"):
        read_task(good)


def test_wrong_dtype_in_file(good: Path):
    with h5py.File(good, "r+") as f:
        a = f["data/demo_0/hand_pos"][()]
        del f["data/demo_0/hand_pos"]
        f["data/demo_0/hand_pos"] = a.astype(np.float32)
    assert validate(good) == [
        f"{good}: data/demo_0/hand_pos has dtype float32, expected float64"]


def test_several_problems_all_reported(good: Path):
    with h5py.File(good, "r+") as f:
        del f["data/demo_0/time"]
        f["data/demo_2"].attrs["arm"] = "up"
    problems = validate(good)
    assert len(problems) == 2
    with pytest.raises(DatasetError, match=r"^2 problems:"):
        read_task(good)


# --------------------------------------------------------------------------------------------
# files that are not what they should be


@pytest.mark.parametrize("keep", [0.5, 0.9, 0.99])
def test_truncated_file(good: Path, keep: float):
    raw = good.read_bytes()
    good.write_bytes(raw[: int(len(raw) * keep)])
    problems = validate(good)
    assert len(problems) == 1 and problems[0].startswith(f"{good}: is a truncated or corrupt "
                                                         "HDF5 file"), problems
    with pytest.raises(DatasetError, match="truncated"):
        read_task(good)


def test_corrupt_chunk(good: Path):
    """A flipped byte inside a compressed array is caught by its checksum."""
    with h5py.File(good, "r") as f:
        offset = f["data/demo_0/objects/o1/points"].id.get_chunk_info(0).byte_offset
    raw = bytearray(good.read_bytes())
    raw[offset + 20] ^= 0xFF
    good.write_bytes(bytes(raw))
    problems = validate(good)
    assert any(p.startswith(f"{good}: data/demo_0/objects/o1/points cannot be read")
               for p in problems), problems


def test_not_hdf5(tmp_path: Path):
    path = tmp_path / "demos.h5"
    path.write_text("time,x\n0,1\n")
    assert validate(path) == [f"{path}: is not an HDF5 file (no HDF5 signature in its 11 bytes)"]
    with pytest.raises(DatasetError, match="is not an HDF5 file"):
        read_task(path)
    path.write_bytes(b"")
    assert validate(path) == [f"{path}: is empty (0 bytes), not an HDF5 file"]
    missing = tmp_path / "nope.h5"
    assert validate(missing) == [f"{missing}: no such file"]
    with pytest.raises(DatasetError, match="no such file"):
        read_task(missing)


def test_foreign_hdf5(tmp_path: Path):
    path = tmp_path / "robomimic.hdf5"
    with h5py.File(path, "w") as f:  # a robomimic-like file
        g = f.create_group("data")
        g.attrs["total"] = 10
        g.attrs["env_args"] = "{}"
        g.create_dataset("demo_0/actions", data=np.zeros((10, 7)))
    problems = validate(path)
    assert problems == [f"{path}: is an HDF5 file but not a skillprior task file (data "
                        "attribute 'format' is None, expected 'skillprior.task')"]
    with pytest.raises(DatasetError, match="not a skillprior task file"):
        read_task(path)
    with h5py.File(path, "w") as f:
        f["x"] = np.arange(3)
    assert validate(path) == [f"{path}: is an HDF5 file but not a skillprior task file (it has "
                              "no group 'data'; top level: ['x'])"]


def test_newer_format_version(good: Path):
    with h5py.File(good, "r+") as f:
        f["data"].attrs["format_version"] = 99
    assert validate(good) == [f"{good}: data attribute 'format_version' is 99; this reader "
                              "understands versions 3, 4"]


def test_error_is_value_error():
    assert issubclass(DatasetError, ValueError)
    assert DatasetError("x").problems == ["x"]


def test_no_temp_on_success(tmp_path: Path):
    write_task(tmp_path / "a.h5", make_task(1))
    write_task(tmp_path / "a.h5", make_task(2))  # overwrite
    assert sorted(os.listdir(tmp_path)) == ["a.h5"]
    assert read_task(tmp_path / "a.h5").seed == 2


# --------------------------------------------------------------------------------------------
# integrity (issue 13): every array and every attribute under a checksum; a locked file


def _data_offset(arr: h5py.Dataset) -> int:
    """Byte offset of the array's (first chunk of) data in the file, chunked or contiguous."""
    return arr.id.get_offset() if arr.chunks is None else arr.id.get_chunk_info(0).byte_offset


def test_a_bit_flip_in_a_small_array_is_caught(good: Path):
    """hand_pos (160, 3) has 480 < 1024 elements: no checksum in version 1, read back silently
    with one value changed (finite, no constraint broken)."""
    with h5py.File(good, "r") as f:
        arr = f["data/demo_0/hand_pos"]
        assert arr.size < ds.COMPRESS_MIN_SIZE
        offset, before = _data_offset(arr), arr[()]
    raw = bytearray(good.read_bytes())
    raw[offset + 8 * 7] ^= 0x01  # the lowest mantissa bit of element 7
    good.write_bytes(bytes(raw))
    with h5py.File(good, "r") as f, suppress(OSError):  # the flip is real: a changed value
        assert not np.array_equal(f["data/demo_0/hand_pos"][()], before)
    problems = validate(good)
    assert problems and problems[0].startswith(
        f"{good}: data/demo_0/hand_pos cannot be read (file truncated or corrupt?)"), problems
    with pytest.raises(DatasetError, match="fletcher32"):
        read_task(good)


def test_a_bit_flip_in_an_attribute_is_caught(good: Path):
    """A flipped character of the JSON attrs (still valid JSON, still a valid value)."""
    raw = good.read_bytes()
    assert raw.count(b'"rate_hz": 30.0') == 1
    good.write_bytes(raw.replace(b'"rate_hz": 30.0', b'"rate_hz": 31.0'))
    problems = validate(good)
    assert problems == [f"{good}: data attribute 'checksum' does not match the file's attributes "
                        "and array headers (a flipped bit, or an edit outside write_task)"]
    with pytest.raises(DatasetError, match="checksum"):
        read_task(good)


def test_a_valid_edit_outside_write_task_and_an_unchecked_array_are_reported(good: Path):
    assert validate(good) == []
    with h5py.File(good, "r+") as f:
        f["data/demo_1"].attrs["seed"] = np.int64(7)  # a valid value, not the one written
    assert validate(good) == [f"{good}: data attribute 'checksum' does not match the file's "
                              "attributes and array headers (a flipped bit, or an edit outside "
                              "write_task)"]
    with h5py.File(good, "r+") as f:
        f["data/demo_1"].attrs["seed"] = np.int64(1001)  # back to what was written
        a = f["data/demo_0/time"][()]
        del f["data/demo_0/time"]
        f["data/demo_0/time"] = a  # the same values, contiguous, no checksum
    problems = validate(good)
    assert problems[0] == (
        f"{good}: data/demo_0/time is stored without its fletcher32 checksum (format version 4 "
        "stores every array with one)")
    assert len(problems) == 2 and "'checksum' does not match" in problems[1]  # its header


@pytest.mark.parametrize("version", [1, 2])
def test_files_of_older_versions_are_refused_with_a_clear_error(good: Path, version: int):
    with h5py.File(good, "r+") as f:
        f["data"].attrs["format_version"] = np.int64(version)
    assert validate(good) == [
        f"{good}: data attribute 'format_version' is {version}: the file predates format "
        "version 3 (the head Kinect's frames, single-view models and tracked poses) and is no "
        "longer read; generate it again (python -m skillprior.apps.generate)"]
    with pytest.raises(DatasetError, match="generate it again"):
        read_task(good)


# --------------------------------------------------------------------------------------------
# the head Kinect's frames and the perceived objects (version 3)


def with_kinect(task: TaskData, seed: int = 1, n_points: int = 300) -> TaskData:
    """``task`` with head-Kinect frames in every demo and a perceived model of every object."""
    rng = np.random.default_rng(seed)
    for d in task.demos:
        T = len(d.time)
        frames = np.unique(np.r_[np.arange(0, T, 30), T - 1])
        F = len(frames)
        d.kinect = ds.KinectFrames(
            frame_index=frames,
            camera_pose=np.concatenate([rng.normal(size=(F, 3)), _unit(rng.normal(size=(F, 4)))],
                                       axis=1),
            table_plane=np.concatenate([_unit(rng.normal(size=(F, 3))), rng.normal(size=(F, 1))],
                                       axis=1),
            cloud_points=rng.normal(size=(n_points, 3)),
            cloud_frame=rng.integers(0, F, n_points),
            cloud_object=rng.integers(-1, len(d.objects), n_points),
            settings={"noise": {"axial_c0": 0.0012}, "rate_hz": 1.0})
        for o in d.objects.values():
            Q = 50
            o.perceived = ds.PerceivedObject(
                model_points=rng.normal(size=(Q, 3)), model_normals=_unit(rng.normal(size=(Q, 3))),
                model_gt_part=rng.integers(-1, len(o.part_names), Q),
                model_kind=rng.integers(0, 3, Q),
                pose=np.concatenate([rng.normal(size=(T, 3)), _unit(rng.normal(size=(T, 4)))],
                                    axis=1),
                frame_pose=np.concatenate([rng.normal(size=(F, 3)),
                                           _unit(rng.normal(size=(F, 4)))], axis=1),
                lost=rng.integers(0, 2, F), fitness=rng.uniform(0, 1, F),
                iou=rng.uniform(0, 1, F), visible=rng.integers(0, 5000, F))
    return task


def assert_kinect_equal(a: TaskData, b: TaskData) -> None:
    for da, db in zip(a.demos, b.demos, strict=True):
        assert db.kinect.settings == da.kinect.settings
        for key in checks.KINECT_FLOAT + checks.KINECT_INT:
            assert_arrays_equal(getattr(da.kinect, key), getattr(db.kinect, key))
        for oa, ob in zip(da.objects.values(), db.objects.values(), strict=True):
            for key in checks.PERCEIVED_FLOAT + checks.PERCEIVED_INT:
                assert_arrays_equal(getattr(oa.perceived, key), getattr(ob.perceived, key))


def test_kinect_frames_and_perceived_objects_round_trip(tmp_path: Path, task: TaskData):
    task = with_kinect(task)
    task.demos[1].kinect.cloud_points = np.zeros((0, 3))  # nothing segmented: still valid
    task.demos[1].kinect.cloud_frame = np.zeros(0, np.int64)
    task.demos[1].kinect.cloud_object = np.zeros(0, np.int64)
    path = write_task(tmp_path / "k.h5", task)
    assert validate(path) == []
    back = read_task(path)
    assert_task_equal(task, back)
    assert_kinect_equal(task, back)
    with h5py.File(path, "r") as f:
        assert f["data/demo_0/kinect/cloud_points"].fletcher32
        assert f["data/demo_0/objects/o2/perceived/frame_pose"].fletcher32
    # without them the file is valid too (e.g. data from other code)
    assert read_task(write_task(tmp_path / "plain.h5", make_task())).demos[0].kinect is None


def test_kinect_problems_are_named(tmp_path: Path):
    task = with_kinect(make_task())
    task.demos[0].kinect.frame_index = task.demos[0].kinect.frame_index[::-1].copy()
    task.demos[0].kinect.cloud_object[0] = 3  # only o1..o3: 0..2
    task.demos[1].objects["o2"].perceived = None
    task.demos[2].objects["o1"].perceived.iou[0] = 1.5
    with pytest.raises(DatasetError) as err:
        write_task(tmp_path / "bad.h5", task)
    problems = err.value.problems
    assert any("data/demo_0/kinect/frame_index is not strictly increasing" in p
               for p in problems), problems
    assert any("data/demo_0/kinect/cloud_object has 1 object numbers outside [-1, 2] (first 3"
               in p for p in problems), problems
    assert any("data/demo_1/objects/o2/perceived is missing (the demo has head-Kinect frames"
               in p for p in problems), problems
    assert any("data/demo_2/objects/o1/perceived/iou has 1 values outside [0, 1]" in p
               for p in problems), problems
    assert not (tmp_path / "bad.h5").exists()
    # some demos with frames and some without
    task = with_kinect(make_task())
    task.demos[1].kinect = None
    for o in task.demos[1].objects.values():
        o.perceived = None
    with pytest.raises(DatasetError, match=r"demos \[1\] lack head-Kinect frames"):
        write_task(tmp_path / "bad.h5", task)


def test_a_file_held_open_by_a_writer_is_reported_as_locked_not_corrupt(good: Path, task):
    writer = subprocess.Popen(
        [sys.executable, "-c", "import sys, h5py; f = h5py.File(sys.argv[1], 'r+'); "
         "print('open', flush=True); sys.stdin.read()", str(good)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert writer.stdout.readline().strip() == "open"
        with pytest.raises(ds.DatasetLockedError, match=r"is locked: another process holds it"):
            validate(good)
        with pytest.raises(ds.DatasetLockedError) as e:
            read_task(good)
        assert not isinstance(e.value, DatasetError) and e.value.errno is not None
    finally:
        writer.communicate("", timeout=60)
    assert validate(good) == []  # the writer closed it: healthy
    assert_task_equal(task, read_task(good))


@pytest.mark.parametrize("n_joints", [0, 5])
def test_any_number_of_named_joints_round_trips(tmp_path: Path, n_joints: int):
    t = make_task(n_demos=2)
    for d in t.demos:
        T = d.time.shape[0]
        d.joint_pos = np.arange(T * n_joints, dtype=float).reshape(T, n_joints)
        d.joint_names = [f"joint_{j}" for j in range(n_joints)]
    back = read_task(write_task(tmp_path / "j.h5", t))
    for a, b in zip(t.demos, back.demos, strict=True):
        assert b.joint_pos.shape == (a.time.shape[0], n_joints)
        assert_arrays_equal(a.joint_pos, b.joint_pos)
        assert b.joint_names == a.joint_names


def test_joint_names_must_match_the_joint_columns(tmp_path: Path):
    t = make_task(n_demos=2)
    t.demos[1].joint_names = JOINTS[:5]
    with pytest.raises(DatasetError, match=r"data/demo_1/joint_pos has shape \(160, 8\), "
                                           r"expected \(T, J\) with J = 5"):
        write_task(tmp_path / "j.h5", t)
    assert not (tmp_path / "j.h5").exists()


def test_files_of_version_3_are_still_read(good: Path):
    with h5py.File(good, "r+") as f:
        f["data"].attrs["format_version"] = np.int64(3)
        f["data"].attrs[ds.CHECKSUM_ATTR] = ds._checksum(f)  # as a version-3 writer wrote it
    assert validate(good) == []
    assert read_task(good).demos[0].joint_names == JOINTS

"""A folder of recorded depth frames: written from a rendered demo, read back, perceived
without any truth and stored as a task file; scored against the simulator's truth here."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skillprior.data import DatasetError, read_task
from skillprior.data.frames_folder import read_frames_folder, write_frames_folder
from skillprior.geometry import transform_points, xyzwxyz_to_poses
from skillprior.perception.recorded import import_frames_folder
from skillprior.perception.tracking import pose_errors


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    from skillprior.sim.tasks import get_task
    from skillprior.sim.teach.demonstrator import Demonstrator

    task = get_task("place")
    demo, _, fr = Demonstrator(task, 0).demonstrate(1)
    slot, pic, T_pic = fr.model_view
    T0 = fr.true_poses[slot][0]
    out = write_frames_folder(
        tmp_path_factory.mktemp("rec") / "place_1",
        frames=[(t, f.depth, f.T_base_camera, j)
                for (t, f), j in zip(fr.frames, fr.joints, strict=True)],
        model_view=(pic.depth, pic.T_base_camera, fr.model_view_joints),
        intrinsics=fr.frames[0][1].intrinsics, time=demo.time, hand=fr.hand, held=fr.held,
        seeds={s: c[0] for s, c in fr.centres.items() if s != fr.held},
        model_view_seed=transform_points(T_pic, transform_points(np.linalg.inv(T0),
                                                                 fr.centres[slot][0])),
        objects={s: {"name": o.name, "role": o.role} for s, o in demo.objects.items()},
        joint_pos=demo.joint_pos, task="place", skills=list(task.skills),
        segments={k: list(v) for k, v in demo.segments.items()}, arm=demo.arm,
        joint_names=list(demo.joint_names))
    return out, demo, fr


def test_read_gives_the_frames_with_points_from_depth(folder):
    path, _demo, fr = folder
    rec = read_frames_folder(path)
    assert [t for t, _ in rec.frames] == [t for t, _ in fr.frames]
    _t, f = rec.frames[0]
    raw = fr.frames[0][1]
    assert np.allclose(f.depth, raw.depth, atol=1e-6) and (f.valid == raw.valid).all()
    # the points from the depth lie on the objects: the simulator's own cloud of o2
    from scipy.spatial import cKDTree
    o2 = raw.segmentation == fr.object_ids["o2"]
    mesh = fr.part_samples["o2"][0]
    local = transform_points(np.linalg.inv(fr.true_poses["o2"][0]), f.points[o2 & f.valid])
    assert np.percentile(cKDTree(mesh).query(local)[0], 95) < 0.003
    assert rec.held == "o1" and set(rec.seeds) == {"o2", "o3"}


def test_import_writes_a_task_file_perceived_without_truth(folder, tmp_path):
    path, _demo, fr = folder
    out = import_frames_folder(path, tmp_path / "place.h5")
    data = read_task(out)
    (d,) = data.demos
    assert data.task == "place" and d.kinect.settings["use_truth"] is False
    assert d.kinect.settings["held_co_motion"] == 1.0
    # the objects on the table tracked: their posed models on the true objects
    from scipy.spatial import cKDTree
    for slot in ("o2", "o3"):
        o = d.objects[slot]
        T = xyzwxyz_to_poses(o.perceived.frame_pose)
        for f in (0, len(T) - 1):
            world = transform_points(T[f], o.perceived.model_points)
            true = fr.true_poses[slot][d.kinect.frame_index[f]]
            local = transform_points(np.linalg.inv(true), world)
            d90 = np.percentile(cKDTree(fr.part_samples[slot][0]).query(local)[0], 90)
            assert d90 < 0.01, (slot, f, d90)
    # the held object follows the hand: the same hand-relative pose at every sample
    T = xyzwxyz_to_poses(d.objects["o1"].pose)
    hand = fr.hand
    rel = np.linalg.inv(hand) @ T
    mm, deg = pose_errors(rel, rel[:1].repeat(len(rel), 0))
    assert mm.max() < 1e-6 and deg.max() < 1e-4


def test_bad_folders_say_what_is_wrong(folder, tmp_path):
    path, _, _ = folder
    with pytest.raises(DatasetError, match=r"meta\.json"):
        read_frames_folder(tmp_path)
    meta = json.loads((path / "meta.json").read_text())
    bad = tmp_path / "bad"
    bad.mkdir()
    for name in ("trajectory.npz",):
        (bad / name).write_bytes((path / name).read_bytes())
    (bad / "frames").symlink_to(path / "frames")
    del meta["seeds"]["o2"]
    (bad / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match=r"seeds: none for \['o2'\]"):
        read_frames_folder(bad)
    meta["seeds"]["o2"] = [0, 0, 0]
    meta["frames"][1]["camera_pose"] = [[1, 0, 0], [0, 1, 0]]
    (bad / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match=r"frames\[1\].camera_pose"):
        read_frames_folder(bad)


def test_the_import_command_takes_a_folder_of_recordings(folder, tmp_path):
    """``skillprior-import format=frames``: a folder of two recordings, one demo each."""
    import shutil
    import subprocess
    import sys

    path, demo, _ = folder
    many = tmp_path / "recordings"
    for name in ("b_second", "a_first"):
        shutil.copytree(path, many / name, symlinks=True)
    out = tmp_path / "place_recorded.h5"
    done = subprocess.run(
        [sys.executable, "-m", "skillprior.apps.import_demos", f"src={many}", "format=frames",
         f"out={out}", "progress=false", f"hydra.run.dir={tmp_path / 'run'}"],
        capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["format"] == "frames" and summary["demos"] == 2
    data = read_task(out)
    assert len(data.demos) == 2 and summary["samples"] == 2 * len(demo.time)
    assert data.attrs["frames_folders"] == [str(many / "a_first"), str(many / "b_second")]
    assert [d.seed for d in data.demos] == [0, 1]
    # a folder holding no recording is named in the error, and nothing is written
    empty = tmp_path / "empty"
    empty.mkdir()
    done = subprocess.run(
        [sys.executable, "-m", "skillprior.apps.import_demos", f"src={empty}", "format=frames",
         f"out={tmp_path / 'none.h5'}", f"hydra.run.dir={tmp_path / 'run2'}"],
        capture_output=True, text=True, timeout=300)
    assert done.returncode != 0 and "no recording" in done.stderr
    assert not (tmp_path / "none.h5").exists()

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


def _first_frame_segments(fr):
    """The first picture segmented (noise off, the simulator's robot mask)."""
    from skillprior.perception.kinect import KinectNoise, apply_noise
    from skillprior.perception.segmentation import segment_table_top

    raw = apply_noise(fr.frames[0][1], KinectNoise.off(), np.random.default_rng(0))
    seg = segment_table_top(raw.points, raw.valid, exclude=raw.mask(fr.robot_ids),
                            rng=np.random.default_rng(0))
    return raw, seg


def _true_box(raw, fr, slot, pad=0.01):
    """(2, 3) the box around the object's visible points (the simulator's ids), ``pad`` wider."""
    pts = raw.points[raw.valid & (raw.segmentation == fr.object_ids[slot])]
    return np.stack([pts.min(axis=0) - pad, pts.max(axis=0) + pad])


def test_a_box_seed_names_the_objects_segment(folder):
    from skillprior.perception.segmentation import name_by_seeds

    _path, _demo, fr = folder
    raw, seg = _first_frame_segments(fr)
    boxes = {s: _true_box(raw, fr, s) for s in ("o2", "o3")}
    named = name_by_seeds(seg, raw.points, boxes, 0.1)
    for slot, cluster in named.items():
        ids = raw.segmentation[seg.labels == cluster]
        # the reference: the simulator's ids of the cluster's pixels
        assert np.mean(ids == fr.object_ids[slot]) > 0.9, slot
    # a box for one object and a point for the other name the same segments as two points
    points = {s: c[0] for s, c in fr.centres.items() if s in ("o2", "o3")}
    assert name_by_seeds(seg, raw.points, {"o2": boxes["o2"], "o3": points["o3"]}, 0.1) \
        == name_by_seeds(seg, raw.points, points, 0.1) == named


def test_bad_box_seeds_name_the_object(folder):
    from skillprior.perception.segmentation import name_by_seeds

    _path, _demo, fr = folder
    raw, seg = _first_frame_segments(fr)
    empty = np.array([[5.0, 5.0, 5.0], [5.1, 5.1, 5.1]])
    with pytest.raises(ValueError, match="box of 'o3' holds no segment"):
        name_by_seeds(seg, raw.points, {"o2": _true_box(raw, fr, "o2"), "o3": empty}, 0.1)
    o2 = _true_box(raw, fr, "o2")
    with pytest.raises(ValueError, match="boxes of 'o2' and 'o3' overlap"):
        name_by_seeds(seg, raw.points, {"o2": o2, "o3": o2 + 0.01}, 0.1)
    with pytest.raises(ValueError, match=r"seeds\['o2'\].*min below max"):
        name_by_seeds(seg, raw.points, {"o2": o2[::-1]}, 0.1)


def test_box_seeds_in_meta_json(folder, tmp_path):
    """A box per object in meta.json: written, read back, perceived; bad ones named."""
    import shutil

    path, _demo, fr = folder
    raw, _seg = _first_frame_segments(fr)
    boxes = {s: _true_box(raw, fr, s) for s in ("o2", "o3")}
    box_dir = tmp_path / "boxes"
    shutil.copytree(path, box_dir, symlinks=True)
    meta = json.loads((box_dir / "meta.json").read_text())
    meta["seeds"] = {s: {"box": b.tolist()} for s, b in boxes.items()}
    (box_dir / "meta.json").write_text(json.dumps(meta))
    rec = read_frames_folder(box_dir)
    assert all(np.array_equal(rec.seeds[s], boxes[s]) for s in boxes)
    out = import_frames_folder(box_dir, tmp_path / "boxes.h5")
    (d,) = read_task(out).demos
    assert set(d.objects) == {"o1", "o2", "o3"}
    points = read_task(import_frames_folder(path, tmp_path / "points.h5")).demos[0]
    for slot in ("o2", "o3"):  # the same segments: the same models
        assert np.allclose(d.objects[slot].points, points.objects[slot].points)

    def refused(seeds, match):
        bad = dict(meta, seeds=seeds)
        (box_dir / "meta.json").write_text(json.dumps(bad))
        with pytest.raises(DatasetError, match=match):
            read_frames_folder(box_dir)

    b2 = boxes["o2"].tolist()
    refused({"o2": {"box": b2}, "o3": {"box": (boxes["o2"] + 0.01).tolist()}},
            r"seeds: the boxes of 'o2' and 'o3' overlap")
    refused({"o2": {"box": b2[::-1]}, "o3": [0, 0, 0]}, r"seeds\.o2: box's min .* below its max")
    refused({"o2": {"corners": b2}, "o3": [0, 0, 0]}, r"seeds\.o2: a seed is \[x, y, z\]")
    refused({"o2": [1, 2], "o3": [0, 0, 0]}, r"seeds\.o2: a seed is")
    with pytest.raises(DatasetError, match="overlap"):
        write_frames_folder(tmp_path / "never", frames=[], model_view=(None, None, {}),
                            intrinsics=np.eye(3), time=np.zeros(1), hand=np.eye(4)[None],
                            held="o1", seeds={"o2": boxes["o2"], "o3": boxes["o2"] + 0.01},
                            objects={})
    assert not (tmp_path / "never").exists()

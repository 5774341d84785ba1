"""The evaluation's perception figures and input choice on a hand-built task with head-Kinect
records of known errors (no rendering)."""

import dataclasses

import numpy as np
import pytest
from test_perception_evaluate import fake_task

from skillprior.data import KinectFrames, PerceivedObject
from skillprior.data.views import has_perception, resolve_inputs, with_inputs
from skillprior.perception.evaluate import perception_metrics, plot_demo_frames


def _perceived(data, shift_mm=3.0, iou=0.95):
    """Every object seen at frames 0 and T-1; o2's estimate off by ``shift_mm`` along x at the
    last frame, the others exact; o3 occluded (not visible) in the last frame."""
    demos = []
    for demo in data.demos:
        T = len(demo.time)
        idx = np.array([0, T - 1])
        objects = {}
        for slot, track in demo.objects.items():
            frame_pose = track.pose[idx].copy()
            if slot == "o2":
                frame_pose[1, 0] += shift_mm / 1000
            visible = np.array([100, 0 if slot == "o3" else 100])
            ious = np.array([iou, 0.0 if slot == "o3" else iou])
            objects[slot] = dataclasses.replace(track, perceived=PerceivedObject(
                model_points=track.points[::2], model_normals=track.normals[::2],
                model_gt_part=track.gt_part[::2], model_kind=np.zeros(len(track.points[::2]),
                                                                      np.int64),
                pose=track.pose, frame_pose=frame_pose, lost=np.zeros(2, np.int64),
                fitness=np.ones(2), iou=ious, visible=visible))
        pts = np.concatenate([o.points[:50] for o in demo.objects.values()])
        kinect = KinectFrames(idx, np.tile([0, 0, 1.3, 1, 0, 0, 0.0], (2, 1)),
                              np.tile([0, 0, 1, -0.65], (2, 1)), np.vstack([pts, pts]),
                              np.repeat([0, 1], len(pts)), np.tile(np.repeat([0, 1, 2], 50), 2))
        demos.append(dataclasses.replace(demo, objects=objects, kinect=kinect))
    return dataclasses.replace(data, demos=demos)


def test_tracking_and_segmentation_figures_are_the_built_ones():
    good = perception_metrics(_perceived(fake_task(2), shift_mm=3.0, iou=0.95))
    # visible object-frames: 3 objects at frame 0, o1 and o2 at the last: all 0.95
    assert good["segmentation_iou"] == pytest.approx(0.95)
    assert good["segmentation_frames"] == 2 * 5
    # tracked: o2 and o3 (o1 is held), frame 0 excluded: o2 3 mm, o3 0 mm, in both demos
    assert good["frames"] == 4
    assert good["tracking_error_mm"] == pytest.approx(1.5)
    assert good["tracking_error_mm_p95"] == pytest.approx(3.0)  # of 0, 0, 3, 3
    assert good["held"]["tracking_error_mm"] == pytest.approx(0.0)
    bad = perception_metrics(_perceived(fake_task(2), shift_mm=40.0, iou=0.5))
    assert bad["tracking_error_mm_p95"] > 30 and bad["segmentation_iou"] == pytest.approx(0.5)


def test_inputs_swap_the_models_and_fall_back_without_records():
    raw = fake_task(1)
    assert not has_perception(raw) and resolve_inputs(raw) == "fused_true"
    data = _perceived(raw)
    assert resolve_inputs(data) == "single_view_tracked"
    sv = with_inputs(data, "single_view_tracked")
    o = sv.demos[0].objects["o2"]
    np.testing.assert_array_equal(o.points, o.perceived.model_points)
    assert with_inputs(data, "fused_true") is data
    twice = with_inputs(sv, "single_view_tracked").demos[0].objects["o2"]  # idempotent
    np.testing.assert_array_equal(twice.points, o.points)
    np.testing.assert_array_equal(twice.pose, o.pose)
    with pytest.raises(ValueError, match="inputs must be one of"):
        with_inputs(data, "single_view")


def test_frame_pngs_one_per_frame(tmp_path):
    paths = plot_demo_frames(_perceived(fake_task(1)), 0, tmp_path / "frames")
    assert [p.name for p in paths] == ["frame_000.png", "frame_001.png"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_frame_png_legend_markers_are_text_sized(tmp_path, monkeypatch):
    # the legend's proxy markers were matplotlib's default 6 pt scaled 3x: 18 pt discs that hid
    # the top right of the plan view (rule: no larger than the legend's 7 pt text)
    import matplotlib.figure

    legends = []
    save = matplotlib.figure.Figure.savefig

    def record(fig, *args, **kwargs):
        legends.extend(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", record)
    plot_demo_frames(_perceived(fake_task(1)), 0, tmp_path / "frames")
    assert legends
    for legend in legends:
        text_pt = legend.get_texts()[0].get_fontsize()
        for handle in legend.legend_handles:
            diameter_pt = float(np.sqrt(handle.get_sizes()[0]))
            assert 0 < diameter_pt <= text_pt, (diameter_pt, text_pt)

"""Evaluate part extraction on task files against the ground-truth affordance parts.

    python -m skillprior.apps.evaluate data=outputs/data/place.h5
    python -m skillprior.apps.evaluate data=outputs/data            # every task file there
    python -m skillprior.apps.evaluate data=... mode=oracle         # the ground truth itself

For each task: parts are extracted from every demonstration (:func:`extract_parts`, with the
task file's static environment, the table, as an interaction partner when the file records one in
``attrs["environment"]``; ``+environment=false`` leaves it out), matched across the task's demos
(:func:`match_parts`), and scored by :func:`skillprior.perception.metrics.score_parts` against
the task's affordance parts (``Task.affordance_parts`` / ``Task.affordance_labels``; the whole
object is not one of them): every object that has affordance parts is scored in every demo,
an object or part that extraction missed counts 0, and precision and recall of points are
reported beside the IoU (see :mod:`skillprior.perception.metrics` for the rule). The app writes
``metrics.json`` and one PNG per task like the paper's Fig. 5 (the prototype demo's object
clouds coloured by extracted part, above the affordance parts) into its run directory, and
prints, as its last line, one JSON object with ``mean_part_iou``, ``mean_part_precision``,
``mean_part_recall`` (over every scored object instance of every task), ``per_task`` (those
three, and ``scored_objects``, per task), ``mode_parts_fraction`` (the paper: 87.4 % of object
instances have their mode number of parts, 11.1 % more, 1.5 % fewer) and the full per-task
figures in ``tasks`` (each task's ``per_object`` breaks them down by object slot and
affordance part).

``mode=oracle`` / ``oracle_interacting`` extract the affordance parts themselves (every one /
those the demo's interactions touch), a check of the scoring (oracle: 1.0).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from skillprior.data import TaskData, read_task
from skillprior.data.affordance import affordance_definition, track_affordance_labels
from skillprior.data.views import DEFAULT_INPUTS, resolve_inputs, with_inputs
from skillprior.geometry import transform_points, xyzwxyz_to_poses
from skillprior.perception.environment import environment_clouds
from skillprior.perception.metrics import score_parts
from skillprior.perception.part_sets import PartConfig
from skillprior.perception.task_parts import task_parts
from skillprior.perception.tracking import error_summary, pose_errors

log = logging.getLogger(__name__)

TARGET_IOU = 0.6
"""The target for every task's mean part IoU."""

def perception_metrics(data: TaskData) -> dict | None:
    """Segmentation and tracking figures of the file's head-Kinect records (None without).

    ``segmentation_iou``: mean over every object and frame in which the object was truly
    visible of its segment's IoU (:attr:`PerceivedObject.iou`). Tracking: the estimated poses at
    the frames against the true ones (:func:`~skillprior.perception.tracking.pose_errors`) over
    the tracked objects (every object but the held one, ``o1``, which moves with the hand's
    forward kinematics from its grasp), frame 0 excluded (the model's frame is defined there):
    medians and 95th percentiles, and the same over the moved objects only (true motion over
    the demo > 5 mm or 2°) under ``moved``; ``held`` the held object's errors. A model frame
    other than the object's (the truth-free perception's, from the segment: the file's
    ``kinect.settings["model_frames"]``, ``T_object_model``) is scored against the true pose
    mapped into it. ``grasp``: the truth-free perception's grasp errors (median and max over
    the demos of mm, degrees, ADD-S mm and the model axis's degrees; None where the file has
    none).
    """
    if not data.demos or data.demos[0].kinect is None:
        return None
    ious, groups = [], {"tracked": ([], [], []), "moved": ([], [], []), "held": ([], [], [])}
    grasps = []
    for demo in data.demos:
        idx = np.asarray(demo.kinect.frame_index)
        frames = demo.kinect.settings.get("model_frames") or {}
        if demo.kinect.settings.get("grasp_error") and not demo.kinect.settings.get("use_truth",
                                                                                    True):
            grasps.append(demo.kinect.settings["grasp_error"])
        for slot, track in demo.objects.items():
            held = slot == "o1"  # the held object (the dataset's convention), whatever its role
            seen = track.perceived
            vis = np.asarray(seen.visible) > 0
            ious.extend(np.asarray(seen.iou, float)[vis].tolist())
            est = xyzwxyz_to_poses(seen.frame_pose)
            true = xyzwxyz_to_poses(np.asarray(track.pose)[idx])
            if slot in frames:
                true = true @ np.asarray(frames[slot], np.float64).reshape(4, 4)
            mm, deg = pose_errors(est, true)
            lost = np.asarray(seen.lost, bool)
            sel = slice(1, None)
            span_mm, span_deg = pose_errors(true[:1].repeat(len(true), 0), true)
            keys = ["held"] if held else ["tracked"]
            if not held and (span_mm.max() > 5 or span_deg.max() > 2):
                keys.append("moved")
            for k in keys:
                for acc, x in zip(groups[k], (mm[sel], deg[sel], lost[sel]), strict=True):
                    acc.extend(x.tolist())
    tracked = error_summary(*groups["tracked"])
    return {"segmentation_iou": float(np.mean(ious)) if ious else None,
            "segmentation_frames": len(ious), **tracked,
            "moved": error_summary(*groups["moved"]), "held": error_summary(*groups["held"]),
            "grasp": {k: {"median": float(np.median([g[k] for g in grasps])),
                          "max": float(np.max([g[k] for g in grasps]))}
                      for k in ("mm", "deg", "adds_mm", "axis_deg")} if grasps else None}

Affordance = Callable[[str, object], tuple[np.ndarray, tuple[str, ...]]]
"""(slot, ObjectTrack) -> (affordance label per point (P,) int, -1 = none; the part names)."""


def _affordance(names_of, labels_of) -> Affordance:
    """An :data:`Affordance` from ``names_of(slot)`` (the slot's affordance part names) and
    ``labels_of(slot, track)`` (its points' affordance labels); a slot without parts is all −1."""

    def affordance(slot: str, track) -> tuple[np.ndarray, tuple[str, ...]]:
        names = tuple(names_of(slot))
        if not names:
            return np.full(len(track.gt_part), -1, np.int64), ()
        return np.asarray(labels_of(slot, track), np.int64), names

    return affordance


def file_affordance(data: TaskData) -> Affordance:
    """The ground-truth affordance parts of ``data``'s objects: the file's own definition
    (:func:`skillprior.data.affordance.affordance_definition`: its ``affordance_parts``
    attribute, else the registered task's ``Task.affordance_parts``)."""
    definition = affordance_definition(data)
    return _affordance(lambda slot: definition.get(slot, {}),
                       lambda slot, track: track_affordance_labels(data, slot, track, definition))


def task_affordance(task) -> Affordance:
    """The ground-truth affordance parts of ``task`` (a registered task, e.g.
    ``skillprior.sim.tasks.get_task(name)``: its ``affordance_parts[slot]``, ordered {name:
    catalogue labels}, and ``affordance_labels``)."""
    return _affordance(lambda slot: task.affordance_parts.get(slot, {}),
                       lambda slot, track: task.affordance_labels(slot, list(track.part_names),
                                                                  track.gt_part))


def _with_affordance_labels(data: TaskData, affordance: Affordance) -> TaskData:
    """``data`` with every track's gt_part replaced by its affordance labels (oracle modes)."""
    demos = []
    for demo in data.demos:
        objects = {}
        for key, track in demo.objects.items():
            lab, names = affordance(key, track)
            objects[key] = dataclasses.replace(track, gt_part=lab, part_names=list(names))
        demos.append(dataclasses.replace(demo, objects=objects))
    return dataclasses.replace(data, demos=demos)


def _mean(x) -> float:
    return float(np.mean(x)) if len(x) else 0.0


def evaluate_task(data: TaskData, mode: str = "grabcut", config: PartConfig | None = None,
                  progress: bool = False, environment: bool = True, cache: bool = True,
                  affordance: Affordance | None = None, inputs: str = DEFAULT_INPUTS
                  ) -> tuple[dict, list, object]:
    """Extract, match and score the parts of one task's demos.

    ``environment``: use the file's static environment (``data.attrs["environment"]``, if any)
    as an interaction partner; ``cache``: read and fill the part cache
    (:func:`skillprior.perception.task_parts.task_parts`); ``affordance``: the ground truth
    (default :func:`file_affordance` of ``data``); ``inputs``: the models and poses the
    parts come from (:data:`INPUTS`; the ground truth is the chosen model's labels). Returns
    (metrics, matched parts per demo {object key: PartSet}, MatchReport).
    """
    perception = perception_metrics(data)
    inputs = resolve_inputs(data, inputs)
    data = with_inputs(data, inputs)
    affordance = affordance or file_affordance(data)
    source = _with_affordance_labels(data, affordance) if mode != "grabcut" else data
    parts = task_parts(source, mode=mode, config=config, environment=environment,
                       progress=progress, cache=cache)
    matched, report, seconds = parts.matched, parts.report, parts.seconds
    env = environment_clouds(data.attrs.get("environment")) if environment else {}
    scores: list[tuple[float, float, float]] = []  # per scored object instance
    missed = extra = distractor_parts = 0
    unobserved: list[dict] = []  # affordance parts with no point in the chosen model
    per_object: dict[str, dict] = {}
    for d, demo in enumerate(data.demos):
        for key, track in demo.objects.items():
            ps = matched[d][key]
            lab, names = affordance(key, track)
            if not names:  # no affordance part: nothing to find, every part found is spurious
                distractor_parts += ps.n_parts
                continue
            # a perceived model may never have seen a part (a single view of a held blade):
            # that part scores 0, like a missed one, and is counted
            unseen = [n for a, n in enumerate(names) if not np.any(np.asarray(lab) == a)]
            unobserved.extend({"demo": d, "object": key, "part": n} for n in unseen)
            try:
                s = score_parts(ps.masks, lab, len(names), allow_empty=True)
            except ValueError as err:
                raise ValueError(f"{data.task}, demo {d}, {key} ({track.name}): {err}") from None
            scores.append((s.mean_iou, s.mean_precision, s.mean_recall))
            missed += int(np.all(s.matched < 0))
            extra += s.extra_parts
            slot = per_object.setdefault(key, {"names": [], "role": track.role, "scores": [],
                                               "parts": {n: [] for n in names}})
            if track.name not in slot["names"]:
                slot["names"].append(track.name)
            slot["scores"].append(scores[-1])
            for a, n in enumerate(names):
                slot["parts"].setdefault(n, []).append(
                    (s.iou[a], s.precision[a], s.recall[a], s.matched[a] >= 0))
    sc = np.asarray(scores, float).reshape(-1, 3)
    metrics = {
        "task": data.task,
        "mode": mode,
        "inputs": inputs,
        "perception": perception,
        "environment": sorted(env),
        "n_demos": len(data.demos),
        # over every object instance with affordance parts (a missed one counts 0);
        # None (JSON null) only when the task has no such object
        "mean_part_iou": _mean(sc[:, 0]) if len(sc) else None,
        "mean_part_precision": _mean(sc[:, 1]) if len(sc) else None,
        "mean_part_recall": _mean(sc[:, 2]) if len(sc) else None,
        "scored_objects": len(sc),
        "missed_objects": missed,  # scored instances with no extracted part matched
        "unobserved_parts": unobserved,  # affordance parts the model has no point of (scored 0)
        "extra_parts": int(extra),  # extracted parts on them left unassigned
        "distractor_parts": int(distractor_parts),  # extracted parts on objects without any
        "mode_parts_fraction": float(report.frac_mode),
        "more_parts_fraction": float(report.frac_more),
        "fewer_parts_fraction": float(report.frac_fewer),
        "objects_without_parts": [{"demo": int(d), "object": str(k)}
                                  for d, k in report.without_parts],
        "seconds_per_demo": float(np.median(seconds)),  # of the run that filled the cache
        "from_cache": parts.cached,
        # per scored object slot: its means, and per affordance part its means and the share
        # of demos in which some extracted part was matched to it
        "per_object": {
            key: {"names": v["names"], "role": v["role"],
                  "mean_part_iou": _mean([x[0] for x in v["scores"]]),
                  "mean_part_precision": _mean([x[1] for x in v["scores"]]),
                  "mean_part_recall": _mean([x[2] for x in v["scores"]]),
                  "parts": {p: {"iou": _mean([x[0] for x in xs]),
                                "precision": _mean([x[1] for x in xs]),
                                "recall": _mean([x[2] for x in xs]),
                                "found": _mean([float(x[3]) for x in xs]),
                                "demos": len(xs)}
                            for p, xs in v["parts"].items()}}
            for key, v in per_object.items()},
    }
    return metrics, matched, report


def plot_task_parts(data: TaskData, matched: list, prototype: int, path,
                    affordance: Affordance | None = None) -> Path:
    """Fig. 5-like PNG: each object of the prototype demo, coloured by extracted part (top row)
    and by ground-truth affordance part (bottom row; default: :func:`file_affordance`), in its
    own frame."""
    affordance = affordance or file_affordance(data)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    demo = data.demos[prototype]
    keys = list(demo.objects)
    fig = plt.figure(figsize=(4 * len(keys), 7.5))
    cmap = plt.get_cmap("tab10")
    for col, key in enumerate(keys):
        track = demo.objects[key]
        aff, aff_names = affordance(key, track)
        rows = (("extracted", matched[prototype][key].labels, None),
                ("affordance parts", aff, list(aff_names)))
        for row, (title, labels, names) in enumerate(rows):
            ax = fig.add_subplot(2, len(keys), row * len(keys) + col + 1, projection="3d")
            colours = np.where(labels[:, None] >= 0, cmap(np.maximum(labels, 0) % 10),
                               (0.8, 0.8, 0.8, 1.0))
            p = track.points
            ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=colours, s=2, depthshade=False)
            ax.set_box_aspect(np.ptp(p, axis=0) + 1e-3)
            ax.set_title(f"{key} {track.name} ({track.role}): {title}", fontsize=9)
            ax.set_xticks([]), ax.set_yticks([]), ax.set_zticks([])
            if names:
                present = sorted(set(labels[labels >= 0].tolist()))
                handles = [plt.Line2D([], [], marker="o", ls="", color=cmap(i % 10),
                                      label=names[i]) for i in present]
                ax.legend(handles=handles, fontsize=7, loc="upper left")
    fig.suptitle(f"{data.task}: parts extracted from demonstration {prototype} "
                 "(grey: no part)")
    fig.tight_layout()
    path = Path(path)
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path


PERCEPTION_KEYS = ("segmentation_iou", "tracking_error_mm", "tracking_error_mm_p95",
                   "tracking_error_deg", "tracking_error_deg_p95")


def _pooled_perception(tasks: dict) -> dict:
    """The perception figures over every task: the segmentation IoU weighted by frames, the
    tracking errors' medians and 95th percentiles taken as the frame-weighted mean of the
    tasks' (an approximation of the pooled percentile, exact for one task)."""
    per = [m["perception"] for m in tasks.values() if m.get("perception")]
    out: dict = {k: None for k in PERCEPTION_KEYS}
    seg = [(p["segmentation_iou"], p["segmentation_frames"]) for p in per
           if p["segmentation_iou"] is not None]
    if seg:
        out["segmentation_iou"] = float(np.average([a for a, _ in seg],
                                                   weights=[w for _, w in seg]))
    trk = [p for p in per if p["frames"]]
    for k in PERCEPTION_KEYS[1:]:
        if trk:
            out[k] = float(np.average([p[k] for p in trk], weights=[p["frames"] for p in trk]))
    moved = [p["moved"] for p in per if p["moved"]["frames"]]
    out["tracking_moved"] = {k: float(np.average([p[k] for p in moved],
                                                 weights=[p["frames"] for p in moved]))
                             for k in PERCEPTION_KEYS[1:]} if moved else None
    out["tracking_frames"] = int(sum(p["frames"] for p in per))
    return out


def plot_demo_frames(data: TaskData, demo_index: int, directory) -> list[Path]:
    """One PNG per head-Kinect frame of a demo: the segmented cloud coloured by the object it
    was assigned to (grey: none), each object's single-view model at its tracked pose overlaid
    (black dots), seen from above and from the robot's side. Returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    demo = data.demos[demo_index]
    k = demo.kinect
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    cmap = plt.get_cmap("tab10")
    slots = sorted(demo.objects, key=lambda s: int(s[1:]))
    pts, fr, obj = (np.asarray(k.cloud_points), np.asarray(k.cloud_frame),
                    np.asarray(k.cloud_object))
    lo, hi = pts.min(axis=0) - 0.05, pts.max(axis=0) + 0.05
    paths = []
    for f, sample in enumerate(np.asarray(k.frame_index)):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
        sel = fr == f
        colours = np.where(obj[sel, None] >= 0, cmap(np.maximum(obj[sel], 0) % 10),
                           (0.7, 0.7, 0.7, 1.0))
        for ax, (a, b, la, lb) in zip(axes, ((1, 0, "y (m)", "x (m)"), (1, 2, "y (m)", "z (m)")),
                                      strict=True):
            ax.scatter(pts[sel, a], pts[sel, b], c=colours, s=2, linewidths=0)
            for i, slot in enumerate(slots):
                seen = demo.objects[slot].perceived
                T = xyzwxyz_to_poses(seen.frame_pose[f])
                m = transform_points(T, np.asarray(seen.model_points))
                ax.scatter(m[::3, a], m[::3, b], s=0.5, c="k", linewidths=0)
                ax.scatter([], [], color=cmap(i % 10), s=25,  # a 5 pt disc in the legend
                           label=f"{slot} {demo.objects[slot].name}"
                                 + (" (lost)" if seen.lost[f] else ""))
            ax.set_xlim(hi[a], lo[a])
            ax.set_ylim(lo[b], hi[b])
            ax.set_aspect("equal")
            ax.set_xlabel(la)
            ax.set_ylabel(lb)
        axes[0].legend(fontsize=7, loc="upper right")
        fig.suptitle(f"{data.task}, demo {demo_index}, frame {f} (t = "
                     f"{float(demo.time[sample]):.2f} s): segments by colour, tracked "
                     "single-view models in black")
        fig.tight_layout()
        path = directory / f"frame_{f:03d}.png"
        tmp = path.with_suffix(".tmp.png")
        fig.savefig(tmp, dpi=90)
        plt.close(fig)
        os.replace(tmp, path)
        paths.append(path)
    return paths


def task_files(data) -> list[Path]:
    """The task files named by ``data``: one .h5 file, or every .h5 file in a directory."""
    path = Path(data)
    if path.is_dir():
        files = sorted(path.glob("*.h5"))
        if not files:
            raise FileNotFoundError(f"no .h5 task files in {path}")
        return files
    if not path.is_file():
        raise FileNotFoundError(f"data={data}: no such file or directory")
    return [path]


def evaluate(data, out_dir, mode: str = "grabcut", environment: bool = True,
             cache: bool = True, affordance: Affordance | None = None,
             inputs: str = DEFAULT_INPUTS, frame_pngs: bool = True) -> dict:
    """Evaluate every task file in ``data``; writes PNGs and metrics.json into ``out_dir``.
    ``inputs``: :data:`INPUTS`; ``frame_pngs``: one PNG per head-Kinect frame of each task's
    first demo (:func:`plot_demo_frames`) under ``frames_<task>/``.
    ``cache``: read and fill the part cache (the experiments reuse its extractions);
    ``affordance``: the ground truth for every file (default: each file's own)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tasks = {}
    for file in task_files(data):
        raw = read_task(file)
        task = with_inputs(raw, resolve_inputs(raw, inputs))
        aff = affordance or file_affordance(task)
        metrics, matched, report = evaluate_task(raw, mode=mode, progress=True,
                                                 environment=environment, cache=cache,
                                                 affordance=aff, inputs=inputs)
        if frame_pngs and raw.demos and raw.demos[0].kinect is not None:
            metrics["frame_pngs"] = [str(p) for p in plot_demo_frames(
                raw, 0, out / f"frames_{raw.task}")]
        votes = list(report.prototype.values())
        prototype = max(set(votes), key=votes.count) if votes else 0
        metrics["png"] = str(plot_task_parts(task, matched, prototype,
                                             out / f"parts_{task.task}.png", aff))
        metrics["file"] = str(file)
        tasks[task.task] = metrics
        log.info("%s: mean part IoU %s (precision %s, recall %s) over %d objects, mode number "
                 "of parts %.1f %%%s", task.task, *("none" if metrics[k] is None
                                                    else f"{metrics[k]:.2f}" for k in
                                                    ("mean_part_iou", "mean_part_precision",
                                                     "mean_part_recall")),
                 metrics["scored_objects"], 100 * metrics["mode_parts_fraction"],
                 " (from the part cache)" if metrics["from_cache"] else "")
    scored = {t: m for t, m in tasks.items() if m["scored_objects"]}

    def pooled(name: str) -> float | None:  # over every scored object instance of every task
        if not scored:
            return None
        return float(np.average([m[name] for m in scored.values()],
                                weights=[m["scored_objects"] for m in scored.values()]))

    weights = [m["n_demos"] for m in tasks.values()]
    summary = {
        "mode": mode,
        # the inputs used (a file without head-Kinect records falls back to fused_true)
        "inputs": "+".join(sorted({m["inputs"] for m in tasks.values()})) or inputs,
        **_pooled_perception(tasks),
        "mean_part_iou": pooled("mean_part_iou"),
        "mean_part_precision": pooled("mean_part_precision"),
        "mean_part_recall": pooled("mean_part_recall"),
        "target_iou": TARGET_IOU,
        "tasks_below_target": sorted(t for t, m in scored.items()
                                     if m["mean_part_iou"] < TARGET_IOU),
        "per_task": {t: {**{k: m[k] for k in ("mean_part_iou", "mean_part_precision",
                                               "mean_part_recall", "scored_objects",
                                               "missed_objects", "seconds_per_demo")},
                         **{k: (m["perception"] or {}).get(k) for k in PERCEPTION_KEYS}}
                     for t, m in tasks.items()},
        "mode_parts_fraction": float(np.average([m["mode_parts_fraction"]
                                                 for m in tasks.values()], weights=weights)),
        "tasks_without_scored_objects": sorted(set(tasks) - set(scored)),
        "tasks": tasks,
    }
    tmp = out / "metrics.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2, allow_nan=False))
    os.replace(tmp, out / "metrics.json")
    return summary

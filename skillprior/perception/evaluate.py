"""Evaluate part extraction on task files: IoU against the ground-truth parts, part counts, time.

    python -m skillprior.perception.evaluate data=outputs/data/place.h5
    python -m skillprior.perception.evaluate data=outputs/data            # every task file there
    python -m skillprior.perception.evaluate data=... mode=oracle         # the ground-truth parts

For each task: parts are extracted from every demonstration (:func:`extract_parts`, with the
task file's static environment, the table, as an interaction partner when the file records one in
``attrs["environment"]``; ``+environment=false`` leaves it out), matched across the task's demos
(:func:`match_parts`), and scored with :func:`part_iou` on the objects
that take part in the task (every role but ``distractor``). The app writes ``metrics.json`` and
one PNG per task like the paper's Fig. 5 (the prototype demo's object clouds coloured by part,
above the ground truth) into its run directory, and prints, as its last line, one JSON object
with ``mean_part_iou``, ``mode_parts_fraction`` (the paper: 87.4 % of object instances have
their mode number of parts, 11.1 % more, 1.5 % fewer) and per-task figures (each task's
``per_object`` breaks its IoU down by object slot and interacting ground-truth part).
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import numpy as np

from skillprior.perception.environment import environment_clouds
from skillprior.perception.parts import PartConfig, part_iou, per_part_iou
from skillprior.perception.task_parts import task_parts
from skillprior.sim.dataset import TaskData, read_task

log = logging.getLogger(__name__)


def evaluate_task(data: TaskData, mode: str = "grabcut", config: PartConfig | None = None,
                  progress: bool = False, environment: bool = True, cache: bool = True
                  ) -> tuple[dict, list, object]:
    """Extract, match and score the parts of one task's demos.

    ``environment``: use the file's static environment (``data.attrs["environment"]``, if any)
    as an interaction partner; ``cache``: read and fill the part cache
    (:func:`skillprior.perception.task_parts.task_parts`). Returns (metrics, matched parts per
    demo {object key: PartSet}, MatchReport).
    """
    parts = task_parts(data, mode=mode, config=config, environment=environment,
                       progress=progress, cache=cache)
    matched, report, seconds = parts.matched, parts.report, parts.seconds
    env = environment_clouds(data.attrs.get("environment")) if environment else {}
    ious = []
    per_object: dict[str, dict] = {}  # slot -> names, role, IoU per interacting gt part
    for d, demo in enumerate(data.demos):
        for key, track in demo.objects.items():
            if track.role == "distractor":
                continue
            ps = matched[d][key]
            ious.append(part_iou(ps.labels, track.gt_part, ps.interacting))
            slot = per_object.setdefault(key, {"names": [], "role": track.role, "iou": [],
                                               "parts": {}})
            if track.name not in slot["names"]:
                slot["names"].append(track.name)
            slot["iou"].append(ious[-1])
            for g, v in per_part_iou(ps.labels, track.gt_part, ps.interacting).items():
                slot["parts"].setdefault(track.part_names[g], []).append(v)
    ious = np.asarray(ious, dtype=float)
    metrics = {
        "task": data.task,
        "mode": mode,
        "environment": sorted(env),
        "n_demos": len(data.demos),
        # None (JSON null) when no relevant object got a part: never a NaN in the output
        "mean_part_iou": float(np.nanmean(ious)) if np.isfinite(ious).any() else None,
        "scored_objects": int(np.isfinite(ious).sum()),
        "mode_parts_fraction": float(report.frac_mode),
        "more_parts_fraction": float(report.frac_more),
        "fewer_parts_fraction": float(report.frac_fewer),
        "objects_without_parts": [{"demo": int(d), "object": str(k)}
                                  for d, k in report.without_parts],
        "seconds_per_demo": float(np.median(seconds)),  # of the run that filled the cache
        "from_cache": parts.cached,
        # per relevant object slot: mean IoU, and per interacting gt part its mean IoU and the
        # number of demos in which it interacted
        "per_object": {
            key: {"names": v["names"], "role": v["role"],
                  "mean_part_iou": (float(np.nanmean(v["iou"])) if np.isfinite(v["iou"]).any()
                                    else None),
                  "parts": {p: {"iou": float(np.mean(x)), "demos": len(x)}
                            for p, x in sorted(v["parts"].items())}}
            for key, v in per_object.items()},
    }
    return metrics, matched, report


def plot_task_parts(data: TaskData, matched: list, prototype: int, path) -> Path:
    """Fig. 5-like PNG: each object of the prototype demo, coloured by extracted part (top row)
    and by ground-truth part (bottom row), in its own frame."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    demo = data.demos[prototype]
    keys = list(demo.objects)
    fig = plt.figure(figsize=(4 * len(keys), 7.5))
    cmap = plt.get_cmap("tab10")
    for col, key in enumerate(keys):
        track = demo.objects[key]
        rows = (("extracted", matched[prototype][key].labels, None),
                ("ground truth", track.gt_part, track.part_names))
        for row, (title, labels, names) in enumerate(rows):
            ax = fig.add_subplot(2, len(keys), row * len(keys) + col + 1, projection="3d")
            colours = np.where(labels[:, None] >= 0, cmap(np.maximum(labels, 0) % 10),
                               (0.8, 0.8, 0.8, 1.0))
            p = track.points
            ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=colours, s=2, depthshade=False)
            ax.set_box_aspect(np.ptp(p, axis=0) + 1e-3)
            ax.set_title(f"{key} {track.name} ({track.role}): {title}", fontsize=9)
            ax.set_xticks([]), ax.set_yticks([]), ax.set_zticks([])
            if names is not None:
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
             cache: bool = True) -> dict:
    """Evaluate every task file in ``data``; writes PNGs and metrics.json into ``out_dir``.
    ``cache``: read and fill the part cache (the experiments reuse its extractions)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tasks = {}
    for file in task_files(data):
        task = read_task(file)
        metrics, matched, report = evaluate_task(task, mode=mode, progress=True,
                                                 environment=environment, cache=cache)
        votes = list(report.prototype.values())
        prototype = max(set(votes), key=votes.count) if votes else 0
        metrics["png"] = str(plot_task_parts(task, matched, prototype,
                                             out / f"parts_{task.task}.png"))
        metrics["file"] = str(file)
        tasks[task.task] = metrics
        iou = metrics["mean_part_iou"]
        log.info("%s: mean part IoU %s, mode number of parts %.1f %%%s", task.task,
                 "none" if iou is None else f"{iou:.2f}", 100 * metrics["mode_parts_fraction"],
                 " (from the part cache)" if metrics["from_cache"] else "")
    scored = {t: m for t, m in tasks.items() if m["mean_part_iou"] is not None}
    weights = [m["n_demos"] for m in tasks.values()]
    summary = {
        "mode": mode,
        # over the tasks where some relevant object got parts; the others are listed
        "mean_part_iou": (float(np.average([m["mean_part_iou"] for m in scored.values()],
                                           weights=[m["n_demos"] for m in scored.values()]))
                          if scored else None),
        "mode_parts_fraction": float(np.average([m["mode_parts_fraction"]
                                                 for m in tasks.values()], weights=weights)),
        "tasks_without_parts": sorted(set(tasks) - set(scored)),
        "tasks": tasks,
    }
    tmp = out / "metrics.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2, allow_nan=False))
    os.replace(tmp, out / "metrics.json")
    return summary


def main() -> None:
    import hydra
    from hydra.core.hydra_config import HydraConfig

    @hydra.main(config_path="../../conf", config_name="evaluate", version_base="1.3")
    def app(cfg) -> None:
        summary = evaluate(cfg.data, HydraConfig.get().runtime.output_dir, mode=cfg.mode,
                           environment=bool(cfg.get("environment", True)),
                           cache=bool(cfg.get("cache", True)))
        print(json.dumps(summary, allow_nan=False))

    app()


if __name__ == "__main__":
    main()

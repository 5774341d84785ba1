"""Compare the truth-using and the truth-free head-Kinect perception on the same demos.

    python -m skillprior.apps.generate task=all "task.tasks=[place,pour]" sim=quick \\
        out=outputs/compare/truth perception_truth=true
    python -m skillprior.apps.generate task=all "task.tasks=[place,pour]" sim=quick \\
        out=outputs/compare/truth_free perception_truth=false
    .venv/bin/python scripts/compare_perception.py outputs/compare/truth \\
        outputs/compare/truth_free [--out outputs/bench/perception_truth_free.json]

For every task file present in both folders (the same seed gives the same demonstrations: the
script checks that their hand trajectories are equal) it scores both perceptions
(:func:`skillprior.perception.evaluate.evaluate_task` with the perceived inputs: segmentation
IoU, tracking errors in each model's frame, the held object's errors, the truth-free grasp's
errors, part IoU / precision / recall), and writes them side by side as JSON; it prints a
Markdown table, the JSON as its last line.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from skillprior.data import read_task
from skillprior.perception.evaluate import evaluate_task
from skillprior.runs.folders import write_json_atomic


def _pick(metrics: dict) -> dict:
    p = metrics["perception"] or {}
    held = p.get("held") or {}
    return {"segmentation_iou": p.get("segmentation_iou"),
            "tracking_error_mm": p.get("tracking_error_mm"),
            "tracking_error_deg": p.get("tracking_error_deg"),
            "lost_fraction": p.get("lost_fraction"),
            "held_error_mm": held.get("tracking_error_mm"),
            "held_error_deg": held.get("tracking_error_deg"),
            "grasp": p.get("grasp"),
            "mean_part_iou": metrics["mean_part_iou"],
            "mean_part_precision": metrics["mean_part_precision"],
            "mean_part_recall": metrics["mean_part_recall"]}


def compare(truth_dir: Path, free_dir: Path) -> dict:
    """Per task: {"demos", "truth": figures, "truth_free": figures}."""
    out = {}
    for a in sorted(truth_dir.glob("*.h5")):
        b = free_dir / a.name
        if not b.is_file():
            continue
        ta, tb = read_task(a), read_task(b)
        same = len(ta.demos) == len(tb.demos) and all(
            np.array_equal(x.hand_pos, y.hand_pos)
            for x, y in zip(ta.demos, tb.demos, strict=False))
        if not same:
            raise SystemExit(f"{a.name}: the two files hold different demonstrations")
        out[ta.task] = {"demos": len(ta.demos),
                        "truth": _pick(evaluate_task(ta, cache=False)[0]),
                        "truth_free": _pick(evaluate_task(tb, cache=False)[0])}
    return out


def table(result: dict) -> str:
    keys = ["segmentation_iou", "tracking_error_mm", "tracking_error_deg", "held_error_mm",
            "held_error_deg", "mean_part_iou"]
    rows = ["| task | perception | " + " | ".join(keys) + " |",
            "|---|---|" + "---|" * len(keys)]
    for task, r in result.items():
        for mode in ("truth", "truth_free"):
            cells = [("-" if r[mode][k] is None else f"{r[mode][k]:.3f}") for k in keys]
            rows.append(f"| {task} ({r['demos']}) | {mode} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("truth", type=Path)
    parser.add_argument("truth_free", type=Path)
    parser.add_argument("--out", default="outputs/bench/perception_truth_free.json")
    args = parser.parse_args()
    result = compare(args.truth, args.truth_free)
    if not result:
        parser.error("no task file is in both folders")
    write_json_atomic(args.out, result)
    print(table(result))
    print(json.dumps(result))


if __name__ == "__main__":
    main()

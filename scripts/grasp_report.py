"""The truth-free grasp per demonstration, in task files perceived in different ways, side by side.

    python -m skillprior.apps.generate task=cut sim=quick out=outputs/grasp/after/cut.h5
                                                   # (and pour, place; the same for a baseline)
    .venv/bin/python scripts/grasp_report.py --run before=outputs/grasp/before \\
        --run after=outputs/grasp/after --run truth=outputs/grasp/truth \\
        --archive docs/runs/grasp_free_space       # keep the figures in the repository
    .venv/bin/python scripts/grasp_report.py --archive docs/runs/grasp_free_space  # re-render

For every run (``NAME=DIR``: a folder of task files) and every task file in it, the script
reads each demonstration's grasp error (``kinect.settings["grasp_error"]``, scored against the
simulator's truth: ``adds_mm`` the posed model's mean distance to the truly posed one, ``deg``
the rotation's angle, ``axis_deg`` the model z's; a truth-using file's grasp is the true one)
and whether the free space chose the fit (``grasp_fit["by_free_space"]``), and the task's
segmentation and part IoU (:func:`skillprior.perception.evaluate.evaluate_task`). With
``--archive DIR`` it writes them to ``DIR/results.json`` with ``DIR/run.json`` (date, machine)
and renders the block ``grasp-free-space`` of ``docs/truth_free_perception.md`` from ``DIR``
alone (:data:`DOC_BLOCKS`); without ``--run`` it only re-renders. ``--previous
NAME=FILE:RUN`` adds run ``RUN`` of a former ``results.json`` as ``NAME``. Each demo's hand
trajectory is kept as a short digest: a row counts the demos that are the first row's.
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
from pathlib import Path

import numpy as np

PAGE = Path("docs/truth_free_perception.md")
ARCHIVE = Path("docs/runs/grasp_free_space")
BLOCK = "grasp-free-space"


def collect(runs: dict[str, Path], tasks: list[str] | None = None) -> dict:
    """{run: {task: {"demos": [per-demo grasp figures], "segmentation_iou", "mean_part_iou"}}}."""
    from skillprior.data import read_task
    from skillprior.perception.evaluate import evaluate_task

    out: dict = {}
    for name, folder in runs.items():
        out[name] = {}
        for path in sorted(Path(folder).glob("*.h5")):
            data = read_task(path)
            if tasks and data.task not in tasks:
                continue
            demos = []
            for i, d in enumerate(data.demos):
                s = d.kinect.settings
                err = s.get("grasp_error") or {"adds_mm": 0.0, "deg": 0.0, "axis_deg": 0.0,
                                               "mm": 0.0}
                fit = s.get("grasp_fit") or {}
                seen = fit.get("registered_see_through")
                demos.append({"demo": i, "adds_mm": float(err["adds_mm"]),
                              "deg": float(err["deg"]), "mm": float(err["mm"]),
                              "axis_deg": float(err["axis_deg"]),
                              "by_free_space": bool(fit.get("by_free_space", False)),
                              "registered_see_through": None if seen is None else float(seen),
                              "held_co_motion": s.get("held_co_motion"),
                              "hand": hashlib.sha1(np.ascontiguousarray(d.hand_pos).tobytes())
                              .hexdigest()[:12]})
            metrics = evaluate_task(data, cache=False)[0]
            out[name][data.task] = {
                "demos": demos,
                "segmentation_iou": (metrics["perception"] or {}).get("segmentation_iou"),
                "mean_part_iou": metrics["mean_part_iou"]}
    return out


def archive(result: dict, folder: Path) -> Path:
    """Write ``result`` and the run's date and machine into ``folder`` (committed)."""
    from skillprior.runs.folders import write_json_atomic
    from skillprior.runs.machine import machine_stamp

    folder.mkdir(parents=True, exist_ok=True)
    write_json_atomic(folder / "results.json", result)
    stamp = machine_stamp()
    write_json_atomic(folder / "run.json", {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M"),
        "machine": stamp["machine"], "cpus": stamp["cpus"]})
    return folder


def render(folder: Path) -> str:
    """The block (markers included) from ``folder``'s results.json and run.json alone."""
    result = json.loads((Path(folder) / "results.json").read_text())
    run = json.loads((Path(folder) / "run.json").read_text())
    tasks = sorted({t for r in result.values() for t in r})
    rows = ["| task | perception | demos (as the first row's) | grasp ADD-S mm: median (max) "
            "| grasp ° per demo | axis ° (max) | registered fit seen through % "
            "| chosen by free space | segmentation IoU | part IoU |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for task in tasks:
        first = None
        for name, r in result.items():
            if task not in r:
                continue
            t = r[task]
            hands = [d.get("hand") for d in t["demos"]]
            first = hands if first is None else first
            same = "-" if None in hands or None in first else \
                sum(a == b for a, b in zip(hands, first, strict=False))
            seen = [100 * d["registered_see_through"] for d in t["demos"]
                    if d.get("registered_see_through") is not None]
            seen = f"{min(seen):.1f}-{max(seen):.1f}" if seen else "-"
            adds = [d["adds_mm"] for d in t["demos"]]
            degs = " ".join(f"{d['deg']:.0f}" for d in t["demos"])
            axis = max(d["axis_deg"] for d in t["demos"])
            chosen = sum(d["by_free_space"] for d in t["demos"])
            seg = "-" if t["segmentation_iou"] is None else f"{t['segmentation_iou']:.3f}"
            part = "-" if t["mean_part_iou"] is None else f"{t['mean_part_iou']:.3f}"
            rows.append(f"| {task} | {name} | {len(adds)} ({same}) | {np.median(adds):.1f} "
                        f"({max(adds):.1f}) | {degs} | {axis:.1f} | {seen} | {chosen} | {seg} "
                        f"| {part} |")
    note = (f"*Figures from `docs/runs/{Path(folder).name}/results.json` ({run['date']} UTC, "
            f"{run['cpus']} CPUs; `scripts/grasp_report.py`).*")
    return "\n".join([f"<!-- {BLOCK}:begin -->", *rows, "", note, f"<!-- {BLOCK}:end -->"])


DOC_BLOCKS = [(PAGE, BLOCK, render, ARCHIVE)]


def replace_block(text: str, block: str, name: str = BLOCK) -> str:
    """``text`` with its marked block ``name`` replaced by ``block`` (markers included)."""
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f"the page needs exactly one {begin} … {end} block")
    head, rest = text.split(begin)
    return head + block + rest.split(end, 1)[1]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", action="append", default=[], metavar="NAME=DIR")
    parser.add_argument("--tasks", nargs="*", default=None)
    parser.add_argument("--previous", action="append", default=[], metavar="NAME=JSON:RUN",
                        help="keep run RUN of a former results.json JSON as NAME")
    parser.add_argument("--archive", type=Path, default=ARCHIVE)
    parser.add_argument("--page", type=Path, default=PAGE)
    args = parser.parse_args(argv)
    runs = {}
    for item in args.run:
        name, sep, folder = item.partition("=")
        if not sep or not name or not Path(folder).is_dir():
            parser.error(f"--run {item!r}: expected NAME=DIR with an existing DIR")
        runs[name] = Path(folder)
    if runs:
        result = collect(runs, args.tasks)
        for item in args.previous:
            name, _, rest = item.partition("=")
            path, _, run = rest.rpartition(":")
            result[name] = json.loads(Path(path).read_text())[run]
        archive(result, args.archive)
    from skillprior.runs.folders import write_text_atomic

    block = render(args.archive)
    write_text_atomic(args.page, replace_block(args.page.read_text(), block))
    print(block)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

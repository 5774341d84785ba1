"""The simulated world page's tables (``docs/world.md``) from committed artefacts.

    .venv/bin/python scripts/world_page.py --archive-structure       # the declared structure
    .venv/bin/python scripts/world_page.py --archive-evaluate RUN [RUN]  # skillprior-evaluate runs
    .venv/bin/python scripts/docs_blocks.py                              # then rewrite the blocks

The archive ``docs/runs/world/`` (committed, small):

* ``structure.json``: :func:`skillprior.sim.tasks.declared_structure` (what the task files
  declare: parts per scene, features per skill component, relevant pairs), computed from the
  tasks' code, no run needed;
* ``evaluate-<inputs>.json``: a ``python -m skillprior.apps.evaluate data=<the main job's task
  files>`` run's summary less its per-object detail, one per perception input
  (``single_view_tracked``, the default: what the head Kinect saw; ``fused_true``: the fused
  models and true poses), and ``run.json`` (date, machine, CPUs and each run's command).

:data:`DOC_BLOCKS` renders the page's three tables from these alone.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

PAGE = Path("docs/world.md")
WORLD = Path("docs/runs/world")
TASKS = ("place", "push", "tilt", "cut", "pour", "wipe")
PAPER = {"parts_per_scene": "≈ 4.5", "features": "25–31 (mean 27)", "relevant": "9.97 %"}
INPUTS = ("single_view_tracked", "fused_true")


def _load(path: Path):
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing")
    return json.loads(path.read_text(encoding="utf-8"))


def _write_json(path: Path, obj) -> None:
    from skillprior.runs.folders import write_json_atomic

    path.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(path, obj)


def _update_run_json(dst: Path, key: str, entry: dict) -> None:
    from skillprior.runs.machine import machine_stamp

    path = dst / "run.json"
    info = _load(path) if path.is_file() else {}
    stamp = machine_stamp()
    info.update({"machine": stamp["machine"], "cpus": stamp["cpus"]})
    info.setdefault("runs", {})[key] = entry
    _write_json(path, info)


def archive_structure(dst: Path = WORLD) -> Path:
    """Write the built-in tasks' declared structure to ``dst/structure.json``."""
    from skillprior.sim.tasks import declared_structure

    _write_json(dst / "structure.json", declared_structure(TASKS))
    return dst


def _finished(run: Path) -> str:
    """When the run wrote its ``metrics.json`` (UTC): the run folder's name need not be Hydra's
    default ``<date>/<time>`` (``hydra.run.dir=`` chooses another)."""
    from datetime import UTC, datetime

    stamp = (run / "metrics.json").stat().st_mtime
    return datetime.fromtimestamp(stamp, UTC).strftime("%Y-%m-%d %H:%M:%S UTC")


def archive_evaluate(run: Path, dst: Path = WORLD) -> Path:
    """Copy a finished ``skillprior.apps.evaluate`` run's summary (``metrics.json`` less its
    per-object ``tasks`` detail) to ``dst/evaluate-<inputs>.json``, and its date and command to
    ``dst/run.json``."""
    import yaml

    metrics = _load(run / "metrics.json")
    inputs = metrics.get("inputs")
    if inputs not in INPUTS or metrics.get("mode") != "grabcut":
        raise ValueError(f"{run}: not a grabcut evaluation of {' or '.join(INPUTS)} "
                         f"(mode {metrics.get('mode')!r}, inputs {inputs!r})")
    missing = sorted(set(TASKS) - set(metrics.get("per_task", {})))
    if missing:
        raise ValueError(f"{run}: the evaluation lacks the task files of {missing}")
    _write_json(dst / f"evaluate-{inputs}.json", {k: v for k, v in metrics.items()
                                                  if k != "tasks"})
    overrides = yaml.safe_load((run / ".hydra" / "overrides.yaml").read_text()) or []
    _update_run_json(dst, inputs, {
        "date": _finished(run), "command": "python -m skillprior.apps.evaluate " + " ".join(
            "data=outputs/data" if o.startswith("data=") else o for o in overrides
            if not o.startswith("hydra."))})
    return dst


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def render_structure(archive: Path) -> str:
    """Parts per scene, M and relevant pairs per task, over all and the paper's."""
    s = _load(archive / "structure.json")
    per_task, per_skill = s["per_task"], s["features_per_component"]["per_skill"]
    from_task = {t: [per_skill[k] for k in per_skill if k == t or k.startswith(f"{t}_")]
                 for t in TASKS}
    rows = ["| | " + " | ".join(TASKS) + " | all | paper |", "|---" * (len(TASKS) + 3) + "|",
            "| parts per scene | " + " | ".join(str(per_task[t]["parts_per_scene"])
                                               for t in TASKS)
            + f" | {s['parts_per_scene']:.2f} | {PAPER['parts_per_scene']} |",
            "| features per skill component M | " + " | ".join(
                str(from_task[t][0]) for t in TASKS)
            + f" | {s['features_per_component']['mean']:.1f} | {PAPER['features']} |",
            "| relevant (feature, component) pairs | " + " | ".join(
                _pct(per_task[t]["relevant_fraction"]) for t in TASKS)
            + f" | {_pct(s['relevant_fraction'])} | {PAPER['relevant']} |"]
    return (f"From `{archive / 'structure.json'}` "
            "(`skillprior.sim.tasks.declared_structure()`, the tasks' code):\n\n"
            + "\n".join(rows))


def _run_line(archive: Path, inputs: str) -> str:
    info = _load(archive / "run.json")
    run = info["runs"][inputs]
    return f"`{run['command']}`, run {run['date']}, {info['cpus']} CPUs"


def render_parts_fused(archive: Path) -> str:
    """Part extraction on the fused models and true poses, per task."""
    e = _load(archive / "evaluate-fused_true.json")
    rows = ["| task | mean part IoU | precision | recall | s per demo |", "|---|---|---|---|---|"]
    for t in TASKS:
        m = e["per_task"][t]
        iou = f"{m['mean_part_iou']:.2f}"
        if m["mean_part_iou"] < e["target_iou"]:
            iou = f"**{iou}**"
        rows.append(f"| {t} | {iou} | {m['mean_part_precision']:.2f} | "
                    f"{m['mean_part_recall']:.2f} | {m['seconds_per_demo']:.1f} |")
    rows.append(f"| all | {e['mean_part_iou']:.2f} | {e['mean_part_precision']:.2f} | "
                f"{e['mean_part_recall']:.2f} | |")
    below = ", ".join(e["tasks_below_target"]) or "none"
    return (f"From `{archive / 'evaluate-fused_true.json'}` ({_run_line(archive, 'fused_true')}; "
            f"in bold: below the {e['target_iou']} target, {below}; s per demo: the median of "
            "the run that filled the part cache):\n\n" + "\n".join(rows))


def render_perception(archive: Path) -> str:
    """The head-Kinect perception per task: segmentation, tracking, part IoU of both inputs."""
    tracked = _load(archive / "evaluate-single_view_tracked.json")
    fused = _load(archive / "evaluate-fused_true.json")
    rows = ["| task | segmentation IoU | tracking mm, median / p95 | tracking °, median / p95 "
            "| part IoU, single-view + tracked | part IoU, fused + true |",
            "|---|---|---|---|---|---|"]

    def num(x, fmt):
        return "–" if x is None else format(x, fmt)

    for t in TASKS:
        m, f = tracked["per_task"][t], fused["per_task"][t]
        rows.append(
            f"| {t} | {num(m.get('segmentation_iou'), '.2f')} | "
            f"{num(m.get('tracking_error_mm'), '.2f')} / "
            f"{num(m.get('tracking_error_mm_p95'), '.1f')} | "
            f"{num(m.get('tracking_error_deg'), '.2f')} / "
            f"{num(m.get('tracking_error_deg_p95'), '.1f')} | "
            f"{m['mean_part_iou']:.2f} | {f['mean_part_iou']:.2f} |")
    rows.append(f"| all | {num(tracked.get('segmentation_iou'), '.2f')} | "
                f"{num(tracked.get('tracking_error_mm'), '.2f')} / "
                f"{num(tracked.get('tracking_error_mm_p95'), '.1f')} | "
                f"{num(tracked.get('tracking_error_deg'), '.2f')} / "
                f"{num(tracked.get('tracking_error_deg_p95'), '.1f')} | "
                f"{tracked['mean_part_iou']:.2f} | {fused['mean_part_iou']:.2f} |")
    return (f"From `{archive / 'evaluate-single_view_tracked.json'}` "
            f"({_run_line(archive, 'single_view_tracked')}) and "
            f"`{archive / 'evaluate-fused_true.json'}`:\n\n" + "\n".join(rows))


DOC_BLOCKS = [(PAGE, "world-structure", render_structure, WORLD),
              (PAGE, "world-parts-fused", render_parts_fused, WORLD),
              (PAGE, "world-perception", render_perception, WORLD)]
"""The world page's blocks, for ``scripts/docs_blocks.py``."""


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--archive-structure", action="store_true",
                        help=f"write the tasks' declared structure into {WORLD}")
    parser.add_argument("--archive-evaluate", type=Path, nargs="+", metavar="RUN", default=[],
                        help=f"copy skillprior-evaluate runs' summaries into {WORLD}")
    args = parser.parse_args(argv)
    root = Path(__file__).resolve().parents[1]
    try:
        if args.archive_structure:
            print(archive_structure(root / WORLD))
        for run in args.archive_evaluate:
            print(f"{archive_evaluate(run, root / WORLD)}: from {run}")
    except (FileNotFoundError, ValueError, KeyError) as err:
        print(f"world_page: {err}", file=sys.stderr)
        return 2
    print("now: python scripts/docs_blocks.py")
    return 0


if __name__ == "__main__":
    sys.exit(main())

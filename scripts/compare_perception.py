"""Compare the truth-assisted and the truth-free head-Kinect perception on the same demos.

    python -m skillprior.apps.generate task=all seed=0 out=outputs/data_truth \\
        perception_truth=true                       # the main job's demos, perceived with truth
    .venv/bin/python scripts/compare_perception.py outputs/data_truth outputs/data \\
        --archive docs/runs/truth_free              # score both, keep perception.json
    python -m skillprior.apps.pipeline data_dir=outputs/data_truth perception_truth=true
    .venv/bin/python scripts/compare_perception.py --pipeline outputs/pipeline/<date>/<time> \\
        --archive docs/runs/truth_free              # keep that run's artefacts too
    .venv/bin/python scripts/compare_perception.py --archive docs/runs/truth_free  # blocks only

For every task file present in both folders (the same seed gives the same demonstrations: the
script checks that each demo's hand trajectory, joints, true object poses and fused object
models are equal, and records which are not) it scores both perceptions
(:func:`skillprior.perception.evaluate.evaluate_task` with the perceived inputs: segmentation
IoU, tracking errors in each model's frame of the objects on the table and of the held object,
the truth-free grasp's errors, part IoU / precision / recall), per task and over every task
(the tracking percentiles over the frames of all tasks pooled, the part IoU over every scored
object instance; the segmentation IoU also of the table objects and the held object apart;
where some demos differ, because the perception of one mode rejected a layout and the
demonstrator drew another, also the perception figures over the paired demos and the
rejections per mode), and writes them side by side as JSON (``--out``, or ``perception.json`` in
``--archive DIR``, with ``run.json``: date, machine, cpus). ``--generate-log`` adds the
generation's wall times per task from the generator's log lines (``--truth-log`` the
truth-assisted run's).

``--pipeline RUN --archive DIR`` copies a pipeline run on the truth-assisted files into
``DIR/pipeline`` (:func:`readme_results.archive_run`, without the charts). With ``--archive``
the script then rewrites its ``DOC_BLOCKS`` in ``docs/truth_free_perception.md`` from ``DIR``
and the main job's archive ``docs/runs/main_job`` alone: the perception scores per task and
mode, and the experiments on the truth-assisted files beside the main job's (truth-free).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import sys
from pathlib import Path

import numpy as np

PAGE = Path("docs/truth_free_perception.md")
ARCHIVE = Path("docs/runs/truth_free")
MAIN_JOB = Path("docs/runs/main_job")
MODES = {"truth": "truth", "truth_free": "truth-free"}
PRIORS = ("meta", "uniform", "meta_calibrated")
CONTROLS = ("ground_truth", "sabotaged")
PAPER_ORDER = ("place", "push", "tilt", "cut", "pour", "wipe")  # the tables' order of tasks


# --- scoring ----------------------------------------------------------------------------------

def _summary(metrics: dict) -> dict:
    """The figures the comparison shows, from one :func:`evaluate_task` metrics dict (or the
    pooled ``perception_metrics`` and part scores)."""
    p = metrics["perception"] or {}
    keys = ("tracking_error_mm", "tracking_error_mm_p95", "tracking_error_deg",
            "tracking_error_deg_p95", "frames", "lost_fraction")

    def pick(d):
        return {k: (d or {}).get(k) for k in keys}

    return {"segmentation_iou": p.get("segmentation_iou"),
            "segmentation_frames": p.get("segmentation_frames"),
            "table": pick(p), "moved": pick(p.get("moved")), "held": pick(p.get("held")),
            "grasp": p.get("grasp"),
            "mean_part_iou": metrics["mean_part_iou"],
            "mean_part_precision": metrics["mean_part_precision"],
            "mean_part_recall": metrics["mean_part_recall"],
            "scored_objects": metrics["scored_objects"]}


def segmentation_by_role(data) -> dict:
    """The segmentation IoU (mean over the frames in which the object was truly visible, as
    :func:`perception_metrics`' ``segmentation_iou``) of the objects on the table and of the
    held object (``o1``) apart: ``{"table": IoU, "held": IoU}`` (None without a frame)."""
    ious: dict[str, list] = {"table": [], "held": []}
    for demo in data.demos:
        for slot, track in demo.objects.items():
            seen = track.perceived
            vis = np.asarray(seen.visible) > 0
            ious["held" if slot == "o1" else "table"].extend(np.asarray(seen.iou, float)[vis])
    return {k: float(np.mean(v)) if v else None for k, v in ious.items()}


def same_demos(a, b) -> dict:
    """Which of two task files' demos are the same demonstration: equal seeds, hand
    trajectory, joints, true object poses and fused object models (what the simulator made;
    the perception is what may differ)."""
    if len(a.demos) != len(b.demos):
        return {"demos": [len(a.demos), len(b.demos)], "identical": 0, "differing": []}
    differing = []
    for i, (x, y) in enumerate(zip(a.demos, b.demos, strict=True)):
        checks = {"seed": x.seed == y.seed,
                  "hand": np.array_equal(x.hand_pos, y.hand_pos),
                  "joints": np.array_equal(x.joint_pos, y.joint_pos),
                  "objects": sorted(x.objects) == sorted(y.objects)}
        if checks["objects"]:
            checks["true_poses"] = all(np.array_equal(x.objects[s].pose, y.objects[s].pose)
                                       for s in x.objects)
            checks["fused_models"] = all(
                np.array_equal(x.objects[s].points, y.objects[s].points) for s in x.objects)
        bad = sorted(k for k, ok in checks.items() if not ok)
        if bad:
            differing.append({"demo": i, "differs": bad})
    return {"demos": len(a.demos), "identical": len(a.demos) - len(differing),
            "differing": differing}


def rejections(data) -> dict:
    """reason → layouts the demonstrator rejected over the file's demos (the generator's
    ``attrs["demos"][i]["rejections"]``; "perception": the perception failed on a layout, so
    another was drawn)."""
    out: dict[str, int] = {}
    for info in data.attrs.get("demos") or []:
        for reason, n in (info.get("rejections") or {}).items():
            out[reason] = out.get(reason, 0) + int(n)
    return dict(sorted(out.items()))


def _perception_only(data, keep: list[int]) -> dict:
    """The perception figures (no parts) over the demos ``keep`` of ``data``."""
    from skillprior.perception.evaluate import perception_metrics

    sub = dataclasses.replace(data, demos=[data.demos[i] for i in keep])
    fig = _summary({"perception": perception_metrics(sub), "mean_part_iou": None,
                    "mean_part_precision": None, "mean_part_recall": None,
                    "scored_objects": 0})
    return {**{k: fig[k] for k in ("segmentation_iou", "table", "held", "grasp")},
            "segmentation_iou_by_role": segmentation_by_role(sub)}


def _pooled(tasks: dict) -> dict:
    """The figures over every task's demos: the perception's from all demos at once (exact
    pooled medians and percentiles), the part scores' means over every scored instance."""
    from skillprior.perception.evaluate import perception_metrics

    datas = [t["data"] for t in tasks.values()]
    pooled = dataclasses.replace(datas[0], demos=[d for x in datas for d in x.demos])
    n = np.array([t["metrics"]["scored_objects"] for t in tasks.values()], float)

    def mean(key):
        vals = [t["metrics"][key] for t in tasks.values()]
        ok = [(v, w) for v, w in zip(vals, n, strict=True) if v is not None and w > 0]
        return float(np.average([v for v, _ in ok], weights=[w for _, w in ok])) if ok else None

    return {**_summary({"perception": perception_metrics(pooled), "mean_part_iou":
                     mean("mean_part_iou"), "mean_part_precision": mean("mean_part_precision"),
                     "mean_part_recall": mean("mean_part_recall"),
                     "scored_objects": int(n.sum())}),
            "segmentation_iou_by_role": segmentation_by_role(pooled)}


def compare(truth_dir: Path, free_dir: Path, cache: bool = True, progress: bool = True
            ) -> dict:
    """``{"tasks": {task: {"demos", "same_demos", "truth", "truth_free"}}, "overall": {...}}``
    for every task file in both folders (empty ``tasks`` when none is)."""
    from skillprior.data import read_task
    from skillprior.perception.evaluate import evaluate_task

    names = [a.name for a in sorted(Path(truth_dir).glob("*.h5"))
             if (Path(free_dir) / a.name).is_file()]
    scored = {m: {} for m in MODES}
    tasks = {}
    bar = _bar(len(names) * 2, progress)
    for name in names:
        data = {"truth": read_task(Path(truth_dir) / name),
                "truth_free": read_task(Path(free_dir) / name)}
        task = data["truth"].task
        if data["truth_free"].task != task:
            raise SystemExit(f"{name}: task {task!r} against {data['truth_free'].task!r}")
        same = same_demos(data["truth"], data["truth_free"])
        tasks[task] = {"demos": len(data["truth"].demos), "same_demos": same,
                       "rejections": {m: rejections(data[m]) for m in MODES}}
        for mode in MODES:
            metrics = evaluate_task(data[mode], cache=cache)[0]
            scored[mode][task] = {"data": data[mode], "metrics": metrics}
            tasks[task][mode] = {**_summary(metrics),
                                 "segmentation_iou_by_role": segmentation_by_role(data[mode])}
            bar.update(1)
        if 0 < same["identical"] < same["demos"]:  # the perception over the paired demos only
            diff = {d["demo"] for d in same["differing"]}
            keep = [i for i in range(same["demos"]) if i not in diff]
            tasks[task]["paired"] = {"demos": keep, **{m: _perception_only(data[m], keep)
                                                       for m in MODES}}
    bar.close()
    out = {"tasks": tasks}
    if tasks:
        out["overall"] = {"demos": sum(t["demos"] for t in tasks.values()),
                          **{m: _pooled(scored[m]) for m in MODES}}
    return out


def _bar(total: int, on: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc="scoring", unit="file", disable=not on)


_LOG_LINE = re.compile(r"- (?P<task>\w+): (?P<demos>\d+) demos in (?P<wall>[\d.]+) s, of which "
                       r"the head Kinect's perception (?P<perception>[\d.]+) s \(median "
                       r"(?P<median>[\d.]+) s per demo\)")
_WORKER_LINE = re.compile(r"- wrote \S+ \((?P<task>\w+), (?P<wall>[\d.]+) s in its worker\)")


def generation_times(log: Path) -> dict:
    """task → {"wall_s"} and, where the log has them, {"demos", "perception_s",
    "perception_s_median_per_demo"}, from the generator's log lines: a serial run's
    (:func:`skillprior.sim.teach.generate.generate_task`'s summary line per task) or a
    ``jobs=N`` run's (each worker's "wrote ... s in its worker"); the last line of a task
    counts."""
    text = Path(log).read_text(errors="replace")
    out = {}
    for m in _LOG_LINE.finditer(text):
        out[m["task"]] = {"wall_s": float(m["wall"]), "demos": int(m["demos"]),
                          "perception_s": float(m["perception"]),
                          "perception_s_median_per_demo": float(m["median"])}
    for m in _WORKER_LINE.finditer(text):
        out.setdefault(m["task"], {})["wall_s"] = float(m["wall"])
    return out


# --- the docs' blocks -------------------------------------------------------------------------

def _f(x, digits: int = 2) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _pair(d: dict, key: str, digits: int = 2) -> str:
    """``median / p95`` of ``d``'s ``key`` (tracking_error_mm or _deg)."""
    return f"{_f(d.get(key), digits)} / {_f(d.get(key + '_p95'), digits)}"


def _perception_rows(label: str, entry: dict) -> list[str]:
    rows = []
    for mode, name in MODES.items():
        r = entry[mode]
        g = r.get("grasp")
        grasp = "0 (the true grasp)" if mode == "truth" else (
            "–" if not g else f"{g['adds_mm']['median']:.1f} (max {g['adds_mm']['max']:.1f})")
        role = r.get("segmentation_iou_by_role") or {}
        seg = _f(r["segmentation_iou"], 3) + (
            f" ({_f(role['table'])} / {_f(role['held'])})" if role else "")
        rows.append(f"| {label} | {name} | {seg} | "
                    f"{_pair(r['table'], 'tracking_error_mm')} | "
                    f"{_pair(r['table'], 'tracking_error_deg')} | "
                    f"{_pair(r['held'], 'tracking_error_mm', 1)} | "
                    f"{_pair(r['held'], 'tracking_error_deg', 1)} | {grasp} | "
                    f"{_f(r['mean_part_iou'], 3)} |")
    return rows


def render_perception(archive: Path) -> str:
    """The perception table (per task and mode, and over all tasks) and the check that both
    files hold the same demonstrations, from ``archive/perception.json``."""
    result = json.loads((Path(archive) / "perception.json").read_text())
    order = {t: i for i, t in enumerate(PAPER_ORDER)}
    tasks = dict(sorted(result["tasks"].items(), key=lambda kv: (order.get(kv[0], 99), kv[0])))
    lines = ["| task | perception | segmentation IoU (table objects / held) | "
             "table objects mm (median / p95) | "
             "table objects ° (median / p95) | held object mm (median / p95) | "
             "held object ° (median / p95) | grasp ADD-S mm (median, max) | part IoU |",
             "|---|---|---|---|---|---|---|---|---|"]
    for task, entry in tasks.items():
        lines += _perception_rows(f"{task} ({entry['demos']})", entry)
    if "overall" in result:
        lines += _perception_rows(f"**all** ({result['overall']['demos']})", result["overall"])
    same = [t for t, e in tasks.items() if e["same_demos"]["identical"] == e["demos"]]
    lines.append("")
    what = ("equal seeds, hand trajectories, joints, true object poses and fused object "
            "models")
    if len(same) == len(tasks):
        lines.append(f"Both files of each task hold the same demonstrations ({what} in every "
                     "demo of every task); only the perception differs.")
    else:
        lines.append(f"In {_names(same) or 'no task'} both files hold the same demonstrations "
                     f"({what} in every demo); only the perception differs.")
        for task, e in tasks.items():
            if task in same:
                continue
            rej = {m: e["rejections"][m].get("perception", 0) for m in MODES}
            lines.append(f"In {task}, {e['demos'] - e['same_demos']['identical']} of "
                         f"{e['demos']} demos differ: the perception rejected "
                         f"{rej['truth']} layouts with the truth and {rej['truth_free']} "
                         "without, and the demonstrator drew another layout for each.")
        paired = {t: e["paired"] for t, e in tasks.items() if "paired" in e}
        if paired:
            lines += ["", "The same figures over the paired demos only (the part IoU is not "
                      "scored on a subset: parts are matched across all of a task's demos):",
                      "", *lines[:2]]
            for task, e in paired.items():
                lines += _perception_rows(f"{task} ({len(e['demos'])} paired)",
                                          {m: {**e[m], "mean_part_iou": None} for m in MODES})
    gen = result.get("generation") or {}
    if gen.get("truth") and gen.get("truth_free"):
        lines.append("")
        lines.append(_generation_line(gen))
    return "\n".join(lines)


def _names(tasks: list[str]) -> str:
    return tasks[0] if len(tasks) == 1 else ", ".join(tasks[:-1]) + " and " + tasks[-1] \
        if tasks else ""


def _generation_line(gen: dict) -> str:
    t, f = gen["truth"], gen["truth_free"]
    per_task = ", ".join(f"{k} {t[k]['wall_s']:.0f} / {v['wall_s']:.0f} s"
                         for k, v in f.items() if k in t)
    note = gen.get("truth_free_note")
    return (f"Generating the files took {sum(v['wall_s'] for v in t.values()) / 60:.1f} min "
            f"with the truth and {sum(v['wall_s'] for v in f.values()) / 60:.1f} min without "
            f"(the tasks' wall times summed{f'; {note}' if note else ''}; per task, with / "
            f"without: {per_task}).")


def _results(run: Path) -> dict:
    return json.loads((Path(run) / "metrics.json").read_text())["results"]


def _pct(x, sd=None) -> str:
    if x is None:
        return "–"
    return f"{100 * x:.1f}" + ("" if sd is None else f" ± {100 * sd:.1f}")


def _rmse(r: dict | None) -> str:
    return "–" if not r else f"{r['rmse_cm']:.2f} ± {r['rmse_cm_sem']:.2f}"


def _successes(summary: dict, prior: str, skill: str = "overall") -> str:
    s = summary.get(prior)
    if not s:
        return "–"
    rate = s["success"][skill]
    n = s["n_executions"] if skill == "overall" else round(
        s["n_executions"] / max(1, len(s["success"]) - 1))
    return f"{100 * rate:.1f} % ({round(rate * n)}/{n})"


def render_experiments(archive: Path) -> str:
    """Feature selection, goal prediction and execution on the truth-assisted files beside
    the main job's (truth-free) figures, from ``archive/pipeline`` and ``docs/runs/main_job``."""
    truth, free = _results(Path(archive) / "pipeline"), _results(MAIN_JOB)
    lines = ["| experiment (extracted parts) | prior | truth-assisted | main job (truth-free) |",
             "|---|---|---|---|"]
    moved, per_skill = [], []
    fs = "feature_selection/extracted"
    if fs in free:
        for metric in ("precision", "recall", "accuracy"):
            for prior in PRIORS:
                a, b = truth[fs].get(prior), free[fs].get(prior)
                lines.append(f"| feature selection: {metric} (%) | {prior} | "
                             f"{_pct(a and a[metric], a and a[metric + '_std'])} | "
                             f"{_pct(b and b[metric], b and b[metric + '_std'])} |")
        a, b = truth[fs]["world"], free[fs]["world"]
        lines.append(f"| feature selection: parts per scene, relevant pairs (%) | – | "
                     f"{a['parts_per_scene']:.1f}, {_pct(a['relevant_fraction'])} | "
                     f"{b['parts_per_scene']:.1f}, {_pct(b['relevant_fraction'])} |")
        moved = [f"{t} {a['per_task'][t]['parts_per_scene']:.0f} → {w['parts_per_scene']:.0f}"
                 for t, w in b.get("per_task", {}).items()
                 if t in a.get("per_task", {})
                 and w["parts_per_scene"] != a["per_task"][t]["parts_per_scene"]]
    gp = "goal_prediction/extracted"
    if gp in free:
        for prior in ("ground_truth", *PRIORS, "all"):
            a, b = truth[gp].get(prior), free[gp].get(prior)
            lines.append(f"| goal prediction: RMSE (cm) | {prior} | {_rmse(a)} | {_rmse(b)} |")
    ex = "execution/extracted"
    if ex in free:
        for prior in (*PRIORS, *CONTROLS):
            lines.append(f"| execution: success | {prior} | {_successes(truth[ex], prior)} | "
                         f"{_successes(free[ex], prior)} |")
        skills = [k for k in free[ex]["meta"]["success"] if k != "overall"]
        per_skill = ["", "Execution per skill (extracted parts), truth-assisted / main job "
                     "(truth-free):", "",
                     "| skill | " + " | ".join(PRIORS) + " |", "|---|" + "---|" * len(PRIORS)]
        for skill in skills:
            cells = [f"{_successes(truth[ex], p, skill)} / {_successes(free[ex], p, skill)}"
                     for p in PRIORS]
            per_skill.append(f"| {skill} | " + " | ".join(cells) + " |")
    if moved:
        lines += ["", f"Parts per scene, truth-assisted → truth-free, where they differ: "
                  f"{', '.join(moved)}."]
    lines += per_skill
    stamp = json.loads((Path(archive) / "pipeline" / "run.json").read_text())
    main_stamp = json.loads((MAIN_JOB / "run.json").read_text())
    lines += ["", f"Truth-assisted: the pipeline run of {stamp['date']} ({stamp['cpus']} CPUs) "
              f"on `{Path(archive) / 'pipeline'}`; main job: the run of {main_stamp['date']} on "
              f"`{MAIN_JOB}` (± 1 std over the trials for feature selection, ± 1 s.e. for goal "
              "prediction; seed 0, 9 skills × 10 repetitions, execution 3 per skill)."]
    return "\n".join(lines)


DOC_BLOCKS = [
    (PAGE, "truth-free-perception", render_perception, ARCHIVE),
    (PAGE, "truth-free-experiments", render_experiments, ARCHIVE),
]


def write_blocks(archive: Path, page: Path = PAGE) -> list[str]:
    """Rewrite this script's blocks of ``page`` whose artefacts ``archive`` holds; returns the
    names of the blocks written."""
    text, written = page.read_text(), []
    for block_page, name, render, _ in DOC_BLOCKS:
        if Path(block_page) != PAGE:
            continue
        try:
            body = render(archive)
        except FileNotFoundError as err:
            print(f"compare_perception: {name} not written ({err})", file=sys.stderr)
            continue
        text = replace_block(text, name, body, str(page))
        written.append(name)
    tmp = page.with_name(f".{page.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, page)
    return written


def replace_block(text: str, name: str, body: str, page: str = "the page") -> str:
    """``text`` with the ``<!-- name:begin -->`` … ``<!-- name:end -->`` block's content
    replaced by ``body``; exactly one of each marker, in order, else ValueError."""
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f"{page} needs exactly one {begin} … {end} block")
    head, rest = text.split(begin)
    return f"{head}{begin}\n{body.strip(chr(10))}\n{end}{rest.split(end, 1)[1]}"


# --- the command ------------------------------------------------------------------------------

def _archive_pipeline(run: Path, archive: Path) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    try:
        from readme_results import archive_run
    finally:
        sys.path.pop(0)
    archive_run(run, archive / "pipeline")
    for chart in (archive / "pipeline").glob("*/*.png"):  # the page shows tables only
        chart.unlink()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("truth", type=Path, nargs="?", help="folder of truth-assisted files")
    parser.add_argument("truth_free", type=Path, nargs="?", help="folder of truth-free files")
    parser.add_argument("--out", type=Path, default=None, help="the JSON (default: "
                        "ARCHIVE/perception.json, else outputs/bench/perception_truth_free.json)")
    parser.add_argument("--archive", type=Path, default=None, metavar="DIR",
                        help="keep the artefacts in DIR (committed) and rewrite the page's blocks")
    parser.add_argument("--pipeline", type=Path, default=None, metavar="RUN",
                        help="a pipeline run on the truth-assisted files, copied into "
                        "DIR/pipeline")
    parser.add_argument("--generate-log", type=Path, default=None,
                        help="the truth-free generation's log (its per-task wall times)")
    parser.add_argument("--truth-log", type=Path, default=None,
                        help="the truth-assisted generation's log")
    parser.add_argument("--generate-note", default="",
                        help="how the truth-free files were generated (jobs, load), for the page")
    parser.add_argument("--no-cache", action="store_true", help="extract the parts afresh")
    args = parser.parse_args(argv)
    if (args.truth is None) != (args.truth_free is None):
        parser.error("give both folders, or neither")
    if args.pipeline is not None and args.archive is None:
        parser.error("--pipeline needs --archive")
    if args.truth is not None:
        from skillprior.runs.folders import write_json_atomic
        from skillprior.runs.machine import machine_stamp

        stamp = machine_stamp()
        result = compare(args.truth, args.truth_free, cache=not args.no_cache)
        if not result["tasks"]:
            parser.error("no task file is in both folders")
        gen = {}
        if args.truth_log:
            gen["truth"] = generation_times(args.truth_log)
        if args.generate_log:
            gen["truth_free"] = generation_times(args.generate_log)
            gen["truth_free_note"] = args.generate_note
        if gen:
            result["generation"] = gen
        out = args.out or (args.archive / "perception.json" if args.archive
                           else Path("outputs/bench/perception_truth_free.json"))
        write_json_atomic(out, result)
        if args.archive is not None:
            from datetime import UTC, datetime

            write_json_atomic(args.archive / "run.json", {
                "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S"),
                "machine": stamp["machine"], "cpus": stamp["cpus"],
                "load_average_start": stamp["load_average_start"]})
        print(render_perception(out.parent) if out.name == "perception.json" else out)
    if args.pipeline is not None:
        _archive_pipeline(args.pipeline, args.archive)
    if args.archive is not None:
        print(f"{PAGE}: {', '.join(write_blocks(args.archive)) or 'no block'} written")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The performance page's tables and timings, from the benchmarks' committed JSON.

    .venv/bin/python scripts/performance_page.py --run ssvs        # run one benchmark, keep it
    .venv/bin/python scripts/performance_page.py --archive ssvs outputs/bench/ssvs.json
    .venv/bin/python scripts/performance_page.py --list            # the benchmarks' commands
    .venv/bin/python scripts/docs_blocks.py                        # rewrite the page's blocks

Every figure of ``docs/performance.md`` sits in a generated block (``DOC_BLOCKS`` below,
written by ``scripts/docs_blocks.py``) rendered from ``docs/runs/bench_<name>/`` alone: the
benchmark's JSON ``<name>.json`` and ``run.json`` (the command, the date it finished, the
machine, its CPUs and the load average at the start and the end, so that a figure from a shared
machine says so). The main job's stage times come from ``docs/runs/main_job/metrics.json``.
``--run NAME`` runs one benchmark (``BENCHES``: the command the page cites) with this
interpreter, writing ``outputs/bench/<name>.json``, then ``--archive``s it; ``--archive NAME
JSON`` copies a JSON already written and writes ``run.json`` beside it. Neither rewrites the
page: ``scripts/docs_blocks.py`` does, from what is committed.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = Path("docs/performance.md")
RUNS = Path("docs/runs")
MAIN_JOB = RUNS / "main_job"

BENCHES = {
    "ssvs": "scripts/bench_ssvs.py --out {out}",
    "render": "scripts/bench_render.py --out {out}",
    "ik": "scripts/bench_ik.py --out {out}",
    "physics": "scripts/bench_physics.py --out {out} --pour-data {data}/pour.h5",
    "parts_2workers": "scripts/bench_parts.py --data {data} --workers 2 --out {out}",
    "parts_1worker": "scripts/bench_parts.py --data {data} --workers 1 --out {out}",
    "power": ("scripts/bench_power.py --out {out} --problems 30 --shapes mixed,noise "
              "--scalings physical,column,component,centimetre,raw"),
    "tests": "scripts/bench_tests.py --out {out}",
}
"""Each benchmark the page quotes: its command (``{out}``: the JSON; ``{data}``: the task
files)."""


def archive_dir(name: str) -> Path:
    """Where benchmark ``name``'s committed JSON and run.json lie."""
    return RUNS / f"bench_{name}"


def archive(name: str, result_json: Path, command: str, root: Path = ROOT) -> Path:
    """Copy ``result_json`` (benchmark ``name``'s output) to ``docs/runs/bench_<name>/`` with
    a run.json (command, the date the JSON was written, machine, CPUs, load averages)."""
    from skillprior.runs.folders import write_json_atomic

    if name not in BENCHES:
        raise ValueError(f"unknown benchmark {name!r}; choose from {sorted(BENCHES)}")
    result = json.loads(result_json.read_text())
    for key in ("machine", "cpus", "load_average_start", "load_average_end"):
        if key not in result:
            raise ValueError(f"{result_json} has no {key!r}: not a benchmark's JSON")
    finished = datetime.datetime.fromtimestamp(result_json.stat().st_mtime, datetime.UTC)
    out = root / archive_dir(name)
    write_json_atomic(out / f"{name}.json", result)
    write_json_atomic(out / "run.json", {
        "bench": name, "command": command,
        "date": result.get("date") or finished.strftime("%Y-%m-%d %H:%M UTC"),
        **{k: result[k] for k in ("machine", "cpus", "load_average_start",
                                  "load_average_end")}})
    return out


def run_bench(name: str, data: Path, root: Path = ROOT) -> Path:
    """Run benchmark ``name`` with this interpreter, then archive its JSON."""
    out = Path("outputs/bench") / f"{name}.json"
    command = BENCHES[name].format(out=out, data=data)
    done = subprocess.run([sys.executable, *shlex.split(command)], cwd=root)
    if done.returncode:
        raise RuntimeError(f"{command} exited with status {done.returncode}")
    return archive(name, root / out, f"python {command}", root)


# --- reading an archive ----------------------------------------------------------------------


def _read(folder: Path, name: str) -> tuple[dict, dict]:
    """A benchmark archive's JSON and run.json."""
    paths = folder / f"{name}.json", folder / "run.json"
    for p in paths:
        if not p.is_file():
            raise FileNotFoundError(f"{p} is missing: run scripts/performance_page.py "
                                    f"--run {name}")
    return json.loads(paths[0].read_text()), json.loads(paths[1].read_text())


def _load(values) -> str:
    return "not recorded" if values is None else f"{values[0]:.1f}"


def stamp(run: dict, folder: Path) -> str:
    """``run.json`` as a sentence: command, date, machine, CPUs, load at start and end."""
    return (f"`{run['command']}`, {run['date']}, {run['cpus']} CPUs ({run['machine']}), "
            f"load average {_load(run['load_average_start'])} at the start and "
            f"{_load(run['load_average_end'])} at the end; JSON in `{folder}`")


def clock(seconds: float) -> str:
    """``508`` → ``8 min 28 s``; under a minute ``42 s``."""
    s = round(seconds)
    return f"{s // 60} min {s % 60} s" if s >= 60 else f"{s} s"


def _ms(seconds: float) -> str:
    return f"{1000 * seconds:.0f} ms"


def _signed(x: float) -> str:
    """``-0.031`` → ``−0.031`` (a minus sign), ``0.12`` → ``+0.120``."""
    return f"{x:+.3f}".replace("-", "−")


def _span(values, fmt) -> str:
    lo, hi = min(values), max(values)
    return fmt(lo) if fmt(lo) == fmt(hi) else f"{fmt(lo)}–{fmt(hi)}"


# --- the blocks ------------------------------------------------------------------------------


def render_measured(runs: Path) -> str:
    """The overview table: render, IK, physics, pours, parts (each row from its archive)."""
    render, render_run = _read(runs / "bench_render", "render")
    ik, ik_run = _read(runs / "bench_ik", "ik")
    physics, physics_run = _read(runs / "bench_physics", "physics")
    two, two_run = _read(runs / "bench_parts_2workers", "parts_2workers")
    one, _ = _read(runs / "bench_parts_1worker", "parts_1worker")
    later = render["later_frame_s"]
    rows = [("demonstrations, six tasks × 15 (head-Kinect frames, segmentation, single-view "
             "models, GICP)", "[the main job](#the-main-job) below",
             "`python -m skillprior.apps.generate task=all`"),
            (f"head-Kinect frame, 640×480 ({render['frames']} frames)",
             f"first {render['first_frame_s']:.1f} s (shaders), then {_ms(later['median'])} "
             f"median, {_ms(later['max'])} at most "
             f"(load {_load(render_run['load_average_start'])})",
             "`scripts/bench_render.py`")]
    for case, what in (("positions", "position targets"),
                       ("full_poses", "full poses")):
        c = ik["cases"][case]
        tol = "1 mm" if c["orientation_tol_rad"] is None else \
            f"1 mm and {c['orientation_tol_rad']:g} rad"
        rows.append((f"IK, {c['targets']} {what}, up to {c['restarts']} restarts",
                     f"{100 * c['reached']:.1f} % within {tol}, {c['wall_s']:.2f} s "
                     f"({ik['threads']} thread, load {_load(ik_run['load_average_start'])})",
                     "`scripts/bench_ik.py`"))
    cases = physics["cases"]
    arm = cases.get("arm_moving")
    spheres = next((k for k in cases if k.endswith("_spheres")), None)
    if arm is not None:
        with_spheres = "" if spheres is None else (
            f"; with {spheres.split('_')[2]} spheres in the cup "
            f"{cases[spheres]['median_ms_per_physics_step']:.2f} ms, "
            f"{cases[spheres]['median_wall_s_per_10s_motion']:.1f} s")
        rows.append(("PhysX step (arm moving, contact logging, recording)",
                     f"{arm['median_ms_per_physics_step']:.2f} ms, "
                     f"{arm['median_wall_s_per_10s_motion']:.1f} s wall per 10 s of motion"
                     f"{with_spheres} (load {_load(physics_run['load_average_start'])})",
                     "`scripts/bench_physics.py`"))
    if "pour" in physics:
        pours = physics["pour"]["runs"]
        ok = sum(bool(r["success"]) for r in pours)
        rows.append(("one ground-truth pour in PhysX",
                     f"{_span([r['wall_s'] for r in pours], lambda s: f'{s:.1f}')} s over "
                     f"{len(pours)} pours ({ok} succeeded), median "
                     f"{physics['pour']['median_wall_s_per_pour']:.1f} s",
                     "`scripts/bench_physics.py --pour-data`"))
    rows.append(("one task execution in PhysX (all its skills)",
                 "per task and prior: [the execution tables](experiments.md#three-seeds)",
                 "`python -m skillprior.apps.execution_seeds`"))
    same = all(two["tasks"][t]["mean_part_iou"] == one["tasks"].get(t, {}).get("mean_part_iou")
               for t in two["tasks"])
    rows.append((f"part extraction, {len(two['tasks'])} tasks, empty cache",
                 f"{two['total_seconds']:.1f} s with {two['workers']} worker processes against "
                 f"{one['total_seconds']:.1f} s in {one['workers']} "
                 f"({'the same' if same else 'DIFFERENT'} mean part IoU per task; load "
                 f"{_load(two_run['load_average_start'])})", "`scripts/bench_parts.py`"))
    one_run = _read(runs / "bench_parts_1worker", "parts_1worker")[1]
    measured = (("render", render_run, "bench_render"), ("IK", ik_run, "bench_ik"),
                ("physics", physics_run, "bench_physics"),
                ("parts, 2 workers", two_run, "bench_parts_2workers"),
                ("parts, 1 worker", one_run, "bench_parts_1worker"))
    machines = {(run["cpus"], run["machine"]) for _, run, _ in measured}
    where = (f"on {next(iter(machines))[0]} CPUs ({next(iter(machines))[1]})"
             if len(machines) == 1 else "")
    each = "; ".join(
        f"{what} {run['date']}, load {_load(run['load_average_start'])} → "
        f"{_load(run['load_average_end'])}"
        + ("" if where else f", {run['cpus']} CPUs ({run['machine']})")
        + f" (`{runs / folder}`)" for what, run, folder in measured)
    lines = ["| what | figure | command |", "|---|---|---|",
             *(f"| {a} | {b} | {c} |" for a, b, c in rows),
             "", f"Measured {where}{' — ' if where else ''}{each}. Load: the 1-minute load "
             "average at the start → at the end; each folder's `run.json` holds the command."]
    return "\n".join(lines)


STAGE_NAMES = {"demonstrations_s": "demonstrations (six tasks × 15, rendered and perceived)",
               "parts_s": "part extraction and scoring"}


def render_main_job(folder: Path) -> str:
    """The main job's wall time per stage (``metrics.json``'s ``timings_s``)."""
    metrics = json.loads((folder / "metrics.json").read_text())
    run = json.loads((folder / "run.json").read_text())
    t = metrics["timings_s"]
    learning = {k: v for k, v in t.items()
                if k.startswith(("feature_selection-", "goal_prediction-"))}
    rows = [(STAGE_NAMES.get(k, k), v) for k, v in t.items() if k in STAGE_NAMES]
    if learning:
        rows.append((f"the {len(learning)} feature-selection and goal-prediction runs",
                     sum(learning.values())))
    for key, value in t.items():
        if key.startswith("execution-"):
            res = metrics["results"][f"execution/{key[len('execution-'):-2]}"]
            first = res[res["priors"][0]]
            skills = [s for s in first["success"] if s != "overall"]
            executions = first["n_executions"] // max(1, len(skills))
            rows.append((f"the execution experiment ({len(skills)} skills × {executions} "
                         f"executions × {len(res['priors'])} priors and {len(res['controls'])} "
                         f"controls, PhysX, {res['wall_s']['workers']} worker processes)", value))
    lines = [f"The main job's `timings_s` (`{folder}/metrics.json`), run {run['date']} on "
             f"{run['cpus']} CPUs ({run['machine']}):", "",
             "| stage | wall time |", "|---|---|",
             *(f"| {name} | {seconds:.0f} s |" for name, seconds in rows),
             f"| total | **{t['total_s']:.0f} s ({clock(t['total_s'])})** |"]
    return "\n".join(lines)


def render_ssvs(folder: Path) -> str:
    """SSVS: both sweeps of the collapsed kernel on the same problems, and Pyro's loop."""
    result, run = _read(folder, "ssvs")
    timing = result["timing"]
    new, old = timing["collapsed"], timing.get("collapsed_per_problem")
    sweeps = result["sweeps"]["warmup"] + result["sweeps"]["num_samples"]

    def cell(kernel, key, bold=False):
        if kernel is None or key not in kernel:
            return ""
        text = f"{kernel[key]:.3f} s" if kernel[key] < 1 else f"{kernel[key]:.2f} s"
        return f"**{text}**" if bold else text

    lines = ["| work | collapsed kernel (default sweep) | per-problem sweep, same run |",
             "|---|---|---|"]
    for label, key in ((f"540 problems (M = 27, N = 5, K+1 = 5, {result['sweeps']['warmup']} + "
                        f"{result['sweeps']['num_samples']} sweeps), 1 chain", "batch540_1chain_s"),
                       ("same, 4 chains", "batch540_4chain_s"),
                       ("one problem, 1 chain", "one_problem_1chain_s")):
        bold = key.startswith("batch")
        lines.append(f"| {label} | {cell(new, key, bold)} | {cell(old, key)} |")
    per_sweep = 1e6 * new["batch540_1chain_s"] / (540 * sweeps)
    text = [f"Medians over {result['repeats']} repeats (the 540-problem rows over fewer), after "
            f"a warm-up call. A problem-sweep costs {per_sweep:.1f} µs of wall time in one "
            "chain of the 540-problem batch"]
    if old is not None:
        text.append(f" against {1e6 * old['batch540_1chain_s'] / (540 * sweeps):.1f} µs in "
                    "the per-problem sweep")
    mcmc = new.get("one_problem_1chain_pyro_mcmc_s")
    if mcmc:
        text.append(f"; one problem through Pyro's per-sweep loop (`MCMC(kernel)`, the same "
                    f"draws) takes {mcmc:.2f} s, {mcmc / new['one_problem_1chain_s']:.1f}× "
                    "the compiled path")
    acc = result.get("accuracy", {}).get("collapsed")
    if acc:
        text.append(f". Against exact enumeration (M = 8, {sweeps} sweeps, 4 chains) the mean "
                    f"largest error of an inclusion probability is {acc['mean_max_abs_error']:.3f}")
    text.append(f". Measured: {stamp(run, folder)}.")
    return "\n".join([*lines, "", "".join(text)])


def render_tests(folder: Path) -> str:
    """The test suite's tiers: wall time and counts."""
    result, run = _read(folder, "tests")

    def counts(tier):
        parts = [f"{tier['passed']} passed"]
        parts += [f"{tier[k]} {label}" for k, label in (
            ("failed", "failed"), ("errors", "errors"), ("skipped", "skipped"),
            ("xpassed", "unexpected passes")) if tier.get(k)]
        xf = tier.get("xfailed", 0)
        if xf:
            parts.append(f"{xf} expected failure{'s' if xf > 1 else ''}")
        return ", ".join(parts)

    tiers = result["tiers"]
    names = {"fast": "the fast tier (`make test`: no `slow`, no `cluster` test)",
             "all": "every test (`make test-all`, with `SKILLPRIOR_REQUIRE_SLURM=1`: the SLURM "
                    "cluster, the installed wheel and the example task's whole chain included)"}
    where = (f"{result['source']}, {run['cpus']} CPUs ({run['machine']}), load average "
             f"{_load(run['load_average_start'])} at the start")
    total = result.get("total_s")
    head = f"From {where}: {clock(total)} in all" if total else f"From {where}"
    if result.get("total_includes"):
        head += f" ({result['total_includes']})"
    body = "; ".join(f"{names.get(name, name)} {clock(t['wall_s'])} ({counts(t)})"
                     for name, t in tiers.items())
    return f"{head}. Of that, {body}. JSON in `{folder}`."


def _cell_key(cell: str) -> tuple:
    shape, n, scaling = cell.split("/")
    return shape, int(n[1:]), scaling


def render_power(folder: Path) -> str:
    """The power benchmark's table and what it says about the shipped default."""
    result, run = _read(folder, "power")
    cells, default = result["cells"], result["settings"]["default_scaling"]
    lines = ["| shape columns | N | scaling | relevant − prior | irrelevant − prior | recall | "
             "false-positive rate |", "|---|---|---|---|---|---|---|"]
    for key in cells:
        shape, n, scaling = _cell_key(key)
        c = cells[key]
        name = f"**{scaling}**" if scaling == default else scaling
        lines.append(f"| {shape} | {n} | {name} | {_signed(c['relevant_minus_prior'])} | "
                     f"{_signed(c['irrelevant_minus_prior'])} | {c['recall']:.2f} | "
                     f"{c['false_positive_rate']:.3f} |")
    s = result["settings"]
    text = [f"{s['problems_per_cell']} problems per cell, seed {s['seed']}, flat prior c = "
            f"{s['prior']}, {s['ssvs']}. Measured: {stamp(run, folder)}."]
    n5, n15 = cells.get(f"mixed/N5/{default}"), cells.get(f"mixed/N15/{default}")
    if n5 and n15:
        def moves(c, n):
            more = c["relevant_minus_prior"] > c["irrelevant_minus_prior"]
            return (f"{'more' if more else 'no more'} than the irrelevant ones' at N = {n} "
                    f"({_signed(c['relevant_minus_prior'])} against "
                    f"{_signed(c['irrelevant_minus_prior'])})")

        short = ", short of 50 %" if n15["recall"] < 0.5 else ""
        text.append(
            f"With the shipped default (`{default}`, mixed shapes) the relevant features' "
            f"posteriors move {moves(n5, 5)} and {moves(n15, 15)}, and the majority vote finds "
            f"{100 * n15['recall']:.0f} % of the planted features at N = 15 (false-positive "
            f"rate {n15['false_positive_rate']:.3f}){short}.")
    half = [k for k, c in cells.items() if _cell_key(k)[1] == 15 and c["recall"] >= 0.5]
    if half:
        found = ", ".join(
            f"`{_cell_key(k)[2]}` ({_cell_key(k)[0]} shapes: recall {cells[k]['recall']:.2f}, "
            f"false-positive rate {cells[k]['false_positive_rate']:.3f})" for k in half)
        text.append(f"At N = 15 more than half the planted features are found only with {found}.")
    return "\n".join([*lines, "", *[f"{t}\n" if i < len(text) - 1 else t
                                    for i, t in enumerate(text)]])


def render_demos_floor(folder: Path) -> str:
    """Why the demonstrations cannot take under a minute: pictures × the render's frame time."""
    render, run = _read(folder, "render")
    frame = render["later_frame_s"]["median"]
    pictures = 6 * 15 * CAPTURE_VIEWS + HEAD_FRAMES
    return (f"The six tasks take about {pictures} pictures ({CAPTURE_VIEWS} capture views per "
            f"demo + {HEAD_FRAMES} head-Kinect frames) at {_ms(frame)} each on lavapipe (the "
            f"render benchmark's median later frame at load "
            f"{_load(run['load_average_start'])}: ≈ {pictures * frame:.0f} s) before "
            "segmentation, noise, IK (each step starts from the last solution: batching changes "
            "the joints) and fusion.")


CAPTURE_VIEWS, HEAD_FRAMES = 12, 584
"""The capture views of one demonstration and the head-Kinect frames of the six tasks."""

DOC_BLOCKS = [
    (PAGE, "perf-measured", render_measured, RUNS),
    (PAGE, "perf-main-job", render_main_job, MAIN_JOB),
    (PAGE, "perf-ssvs", render_ssvs, archive_dir("ssvs")),
    (PAGE, "perf-tests", render_tests, archive_dir("tests")),
    (PAGE, "perf-demos-floor", render_demos_floor, archive_dir("render")),
    (PAGE, "perf-power", render_power, archive_dir("power")),
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--run", metavar="NAME", choices=sorted(BENCHES),
                      help="run benchmark NAME and keep its JSON in docs/runs/bench_NAME")
    mode.add_argument("--archive", nargs=2, metavar=("NAME", "JSON"),
                      help="keep benchmark NAME's JSON (already written) in docs/runs/bench_NAME")
    mode.add_argument("--list", action="store_true", help="the benchmarks and their commands")
    parser.add_argument("--data", type=Path, default=Path("outputs/data"),
                        help="the task files (physics' pours, parts)")
    args = parser.parse_args(argv)
    os.chdir(ROOT)
    try:
        if args.list:
            for name, command in BENCHES.items():
                out = f"outputs/bench/{name}.json"
                print(f"{name:15s} python {command.format(out=out, data=args.data)}")
            return 0
        if args.run:
            out = run_bench(args.run, args.data)
        else:
            name, path = args.archive
            out = archive(name, Path(path), "python " + BENCHES.get(name, "?").format(
                out=path, data=args.data))
    except (FileNotFoundError, ValueError, RuntimeError) as err:
        print(f"performance_page: {err}", file=sys.stderr)
        return 2
    print(f"{out.relative_to(ROOT)}: kept; `scripts/docs_blocks.py` rewrites the page from it")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Copy the main job's results table into the README, between its results markers.

    .venv/bin/python scripts/readme_results.py                      # the newest complete run
    .venv/bin/python scripts/readme_results.py outputs/pipeline/2026-12-14/19-37-50
    .venv/bin/python scripts/readme_results.py outputs/pipeline/<date>/<time> \
        --archive docs/runs/main_job                # keep the run's artefacts in the repository
    .venv/bin/python scripts/readme_results.py docs/runs/main_job   # regenerate from them

``--archive DIR`` first copies what the docs show of the run into ``DIR`` (committed):
``metrics.json``, ``results.md``, ``overrides.yaml``, ``run.json`` (the run's date and the
machine) and each experiment's aggregate ``results.json`` and charts as
``<experiment>-<parts>/<chart>.png``; the block is then written from ``DIR`` and cites it (the
table's experiment folders too), so regenerating from ``DIR`` changes nothing.
    .venv/bin/python scripts/readme_results.py --execution outputs/execution_seeds/default

``--execution DIR`` instead replaces the block between ``<!-- execution-results:begin -->`` and
``<!-- execution-results:end -->`` of the documentation's experiments page
(``docs/experiments.md``) by ``DIR/seeds.md`` (``python -m skillprior.apps.execution_seeds``: the
execution experiment's table over seeds, failure reasons, wall time per execution).
``--readme FILE`` writes another file instead.

    .venv/bin/python scripts/readme_results.py --strip RUN/execution-extracted/png/pour_e1_meta.png

``--strip PNG`` copies an execution's picture strip (first, contact and last head-camera frame)
to ``docs/img/execution_pour_strip.png``, the one copy README and the experiments page show.

The block between ``<!-- pipeline-results:begin -->`` and ``<!-- pipeline-results:end -->`` is
replaced by the run's ``results.md`` (the table ``python -m skillprior.apps.pipeline`` printed),
under
a line that names the run, its wall time per stage and the machine. The file is written
atomically; a run without a complete ``metrics.json`` is refused.

Both blocks are in ``DOC_BLOCKS`` (README's from ``docs/runs/main_job``, the experiments page's
from ``docs/runs/execution_seeds``): ``scripts/docs_blocks.py`` regenerates them with every other
generated block of the docs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
from pathlib import Path

import yaml

BEGIN, END = "<!-- pipeline-results:begin -->", "<!-- pipeline-results:end -->"
EXEC_BEGIN, EXEC_END = "<!-- execution-results:begin -->", "<!-- execution-results:end -->"
README, EXECUTION_PAGE = Path("README.md"), Path("docs/experiments.md")
MAIN_JOB_ARCHIVE, EXECUTION_ARCHIVE = Path("docs/runs/main_job"), Path("docs/runs/execution_seeds")
STRIP = Path("docs/img/execution_pour_strip.png")
STAGES = {"demonstrations_s": "demonstrations", "parts_s": "part extraction and scoring",
          "total_s": "total"}


def latest_run(root: Path) -> Path:
    """The newest pipeline run directory under ``root`` (``<date>/<time>``, as Hydra names
    them) with a metrics.json."""
    runs = sorted(p.parent for p in root.glob("*/*/metrics.json"))
    if not runs:
        raise FileNotFoundError(f"no finished pipeline run under {root} (run `make run`)")
    return runs[-1]


def _minutes(seconds: float) -> str:
    return f"{seconds / 60:.1f} min" if seconds >= 90 else f"{seconds:.0f} s"


def archive_run(run: Path, archive: Path) -> Path:
    """Copy what the docs show of the finished pipeline run ``run`` into ``archive`` (see the
    module docstring); returns ``archive``."""
    for p in (run / "metrics.json", run / "results.md"):
        if not p.is_file():
            raise FileNotFoundError(f"{p} is missing: {run} is not a finished pipeline run")
    from skillprior.runs.folders import copy_file_atomic, write_json_atomic
    from skillprior.runs.machine import machine_stamp

    for name in ("metrics.json", "results.md"):
        copy_file_atomic(run / name, archive / name)
    overrides = run / ".hydra" / "overrides.yaml"
    if overrides.is_file():
        copy_file_atomic(overrides, archive / "overrides.yaml")
    for agg in sorted(run.glob("*/aggregate")):
        for f in sorted([*agg.glob("*.png"), agg / "results.json"]):
            if f.is_file():
                copy_file_atomic(f, archive / agg.parent.name / f.name)
    stamp = machine_stamp()
    day, time = (run.parts[-2:] if len(run.parts) >= 2 else ("", run.name))
    date = f"{day} {time.replace('-', ':')}".strip()  # Hydra's <date>/<time> folders
    write_json_atomic(archive / "run.json", {"run": run.name, "date": date,
                                             "machine": stamp["machine"],
                                             "cpus": stamp["cpus"]})
    return archive


def render(run: Path) -> str:
    """The README block for one pipeline run directory (or its archive)."""
    metrics_path, table_path = run / "metrics.json", run / "results.md"
    for p in (metrics_path, table_path):
        if not p.is_file():
            raise FileNotFoundError(f"{p} is missing: {run} is not a finished pipeline run")
    metrics = json.loads(metrics_path.read_text())
    timings = metrics.get("timings_s") or {}
    stages = [f"{STAGES.get(k, k.removesuffix('_s').replace('-', ', ').replace('_', ' '))} "
              f"{_minutes(v)}" for k, v in timings.items()]
    parts = metrics.get("parts") or {}
    overrides = run / ".hydra" / "overrides.yaml"
    if not overrides.is_file():
        overrides = run / "overrides.yaml"  # an archive's
    given = (yaml.safe_load(overrides.read_text()) or []) if overrides.is_file() else []
    command = " ".join(["python -m skillprior.apps.pipeline", *map(str, given)])
    info = run / "run.json"
    if info.is_file():  # an archive: the machine and date it recorded
        meta = json.loads(info.read_text())
        where = f"{meta['cpus']} CPUs, {meta['machine']}, run {meta['date']}"
    else:
        where = f"{os.cpu_count()} CPUs, {platform.machine()}"
    lines = [f"From `{run}` (`{command}`, {where}); "
             f"wall time: {'; '.join(stages)}.", ""]
    if parts.get("mean_part_iou") is not None:
        lines += [f"Part extraction: mean IoU {parts['mean_part_iou']:.2f}; "
                  f"{100 * parts['mode_parts_fraction']:.1f} % of object instances have their "
                  "mode number of parts (paper: 87.4 %).", ""]
    table = table_path.read_text().strip()
    if info.is_file():  # an archive: its copies of the experiments' folders, not the run's
        table = re.sub(r"from `[^`\n]*/([\w.-]+)`",
                       lambda m: (f"from `{run / m.group(1)}`" if (run / m.group(1)).is_dir()
                                  else m.group(0)), table)
    return "\n".join([BEGIN, *lines, table, END])


def render_execution(root: Path) -> str:
    """The README's execution block from ``root/seeds.md`` (``python -m
    skillprior.apps.execution_seeds``)."""
    table = root / "seeds.md"
    if not table.is_file():
        raise FileNotFoundError(f"{table} is missing: run python -m "
                                f"skillprior.apps.execution_seeds --root {root} (or --collect)")
    text = table.read_text().strip()
    # the table names the folder it was collected in; the block cites where it is read from
    text = re.sub(r"(\), from )`[^`]*`", lambda m: f"{m.group(1)}`{root}`", text, count=1)
    return "\n".join([EXEC_BEGIN, text, EXEC_END])


def replace_block(text: str, block: str, begin: str = BEGIN, end: str = END) -> str:
    """``text`` with the marked block replaced by ``block`` (which includes the markers)."""
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f"the file needs exactly one {begin} … {end} block")
    head, rest = text.split(begin)
    return head + block + rest.split(end, 1)[1]


DOC_BLOCKS = [(README, "pipeline-results", render, MAIN_JOB_ARCHIVE),
              (EXECUTION_PAGE, "execution-results", render_execution, EXECUTION_ARCHIVE)]
"""The two blocks this script writes, for ``scripts/docs_blocks.py``."""


def copy_strip(png: Path, to: Path = STRIP) -> Path:
    """Copy an execution's picture strip ``png`` to ``to`` (atomically); returns ``to``."""
    from skillprior.runs.folders import copy_file_atomic

    if not png.is_file():
        raise FileNotFoundError(f"{png} is missing: give a strip from an execution run's png/")
    return copy_file_atomic(png, to)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", nargs="?", type=Path, help="pipeline run directory "
                        "(default: the newest under outputs/pipeline)")
    parser.add_argument("--readme", type=Path, default=None, metavar="FILE",
                        help=f"the file to write (default: {README}; with --execution, "
                             f"{EXECUTION_PAGE})")
    parser.add_argument("--archive", type=Path, metavar="DIR", default=None,
                        help="copy the run's artefacts into DIR (committed) and write the "
                             "block from there")
    parser.add_argument("--execution", type=Path, metavar="DIR",
                        help="put DIR/seeds.md (python -m skillprior.apps.execution_seeds) "
                             f"in the execution block of {EXECUTION_PAGE} instead")
    parser.add_argument("--strip", type=Path, metavar="PNG",
                        help=f"copy an execution's picture strip PNG to {STRIP} instead")
    args = parser.parse_args(argv)
    if args.strip is not None:
        try:
            print(f"{copy_strip(args.strip)}: from {args.strip}")
        except FileNotFoundError as err:
            print(f"readme_results: {err}", file=sys.stderr)
            return 2
        return 0
    if args.readme is None:
        args.readme = EXECUTION_PAGE if args.execution is not None else README
    try:
        if args.execution is not None:
            run = args.execution
            text = replace_block(args.readme.read_text(), render_execution(run), EXEC_BEGIN,
                                 EXEC_END)
        else:
            run = args.run or latest_run(Path("outputs/pipeline"))
            if args.archive is not None:
                run = archive_run(run, args.archive)
            text = replace_block(args.readme.read_text(), render(run))
    except (FileNotFoundError, ValueError) as err:
        print(f"readme_results: {err}", file=sys.stderr)
        return 2
    tmp = args.readme.with_name(f".{args.readme.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, args.readme)
    print(f"{args.readme}: results from {run}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

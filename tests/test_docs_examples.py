"""Every code block of README.md and the docs pages is exercised, so a drifted example fails.

* ```` ```python ```` blocks run. A page's blocks run in order in one fresh process (later blocks
  use the names of earlier ones, as a reader runs them), in a temporary working directory that
  :data:`PAGES` prepares; a block's test (id ``page:line``, the line of its fence) is that
  block's outcome there. Two markers, on the line above a block, change what is done with it:
  ``<!-- docs-test: skip (why) -->``: not run (the reason is said); ``<!-- docs-test: file
  PATH -->``: a file the page asks the reader to save, written to PATH in the page's directory
  (and run or imported by the page's shell lines). An unmarked block that was not run fails.
* ```` ```bash ````, ```` ```sh ```` and ```` ```console ```` (its ``$ `` lines) blocks: each
  command line is checked without running the job (:func:`check_line`): a Hydra app (an
  installed ``skillprior-<app>`` or ``python -m skillprior.apps.<app>``) is composed with the
  line's overrides, interpolations resolved, so an unknown key, group or option fails, and a
  multirun (``-m``) line composes every combination of its sweeps; an argparse app and a
  ``python scripts/<name>.py`` line have their flags parsed by their own parser; a ``make``
  target must be one of the Makefile's. The page's other lines (running a file the page wrote,
  ``python -c``, ``export``) are run in its directory. A line the test does not know fails.
  Placeholders (``<your CPU partition>``) are replaced as :data:`SHELL_PLACEHOLDERS` says.
* ```` ```yaml ````, ```` ```toml ```` and ```` ```json ```` blocks parse; ```` ```text ```` is
  shown as it is. Every block names its language.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import importlib
import io
import json
import os
import re
import runpy
import shlex
import shutil
import subprocess
import sys
import tomllib
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from unittest import mock

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
SHELL = ("bash", "sh", "console")
PARSED = {"yaml": yaml.safe_load, "toml": tomllib.loads, "json": json.loads}
SHOWN = ("text",)
MARKER = re.compile(r"^\s*<!--\s*docs-test:\s*(skip|file)\s+(.+?)\s*-->\s*$")
FENCE = re.compile(r"^(\s*)```(.*)$")


def pages() -> list[str]:
    """README.md, CONTRIBUTING.md and the documentation pages (docs/runs/ holds run
    artefacts, not pages)."""
    docs = sorted(p for p in (REPO / "docs").rglob("*.md") if "runs" not in p.parts)
    return ["README.md", "CONTRIBUTING.md", *(str(p.relative_to(REPO)) for p in docs)]


# --------------------------------------------------------------------------------------------
# the blocks of a page
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Block:
    """One fenced code block: its page, the line of its opening fence, language, code and
    marker (``("skip", why)``, ``("file", path)`` or None)."""

    page: str
    line: int
    lang: str
    code: str
    marker: tuple[str, str] | None

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}"


def read_blocks(page: str) -> list[Block]:
    """The fenced blocks of ``page`` (a path relative to the repository), in order."""
    lines = (REPO / page).read_text().splitlines()
    blocks, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, lang = m[1], m[2].strip()
        start, body = i, []
        i += 1
        while i < len(lines) and lines[i].strip() != "```":
            body.append(lines[i][len(indent):] if lines[i].startswith(indent) else lines[i])
            i += 1
        if i == len(lines):
            raise AssertionError(f"{page}:{start + 1}: a code block that is never closed")
        above = next((x for x in reversed(lines[:start]) if x.strip()), "")
        mark = MARKER.match(above)
        blocks.append(Block(page, start + 1, lang, "\n".join(body) + "\n",
                            (mark[1], mark[2]) if mark else None))
        i += 1
    return blocks


ALL_BLOCKS = [b for p in pages() for b in read_blocks(p)]


def test_every_block_names_a_language_the_test_knows():
    known = {"python", *SHELL, *PARSED, *SHOWN}
    unknown = [f"{b.id} ({b.lang or 'no language'})" for b in ALL_BLOCKS if b.lang not in known]
    assert not unknown, f"blocks in a language the test does not check: {unknown}"
    assert sum(b.lang == "python" for b in ALL_BLOCKS) >= 10  # the collection found them
    assert sum(b.lang in SHELL for b in ALL_BLOCKS) >= 10


def test_markers_stand_above_python_blocks_and_say_why():
    for b in ALL_BLOCKS:
        if b.marker is not None:
            kind, arg = b.marker
            assert b.lang == "python", f"{b.id}: a docs-test marker above a {b.lang} block"
            if kind == "skip":
                assert re.fullmatch(r"\(.{8,}\)", arg), f"{b.id}: skip needs a reason: {arg}"
            else:
                assert not Path(arg).is_absolute() and ".." not in Path(arg).parts, b.id


@pytest.mark.parametrize("block", [b for b in ALL_BLOCKS if b.lang in PARSED],
                         ids=lambda b: b.id)
def test_a_data_block_parses(block):
    PARSED[block.lang](block.code)


# --------------------------------------------------------------------------------------------
# python blocks: how each page's directory is prepared
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Check:
    """Code run right after the block that contains ``after`` (one block must), in the page's
    namespace, and text that block must print."""

    after: str
    code: str = ""
    prints: tuple[str, ...] = ()


@dataclass(frozen=True)
class Page:
    """How a page's Python blocks run: ``how`` (one line: what its directory holds),
    ``prepare(directory, fixtures) -> {placeholder: text}`` and checks on what they do."""

    how: str
    slow: bool = False
    prepare: Callable[[Path, dict], dict[str, str]] = lambda d, fx: {}
    checks: tuple[Check, ...] = ()
    timeout: int = 900


def prepare_trained_place(d: Path, fx: dict) -> dict[str, str]:
    """Fake task files of the six tasks in outputs/data, and README's own command run there:
    ``python -m skillprior.apps.train task=place``; ``<run>`` is its run folder."""
    shutil.copytree(fx["fake_tasks"](), d / "outputs" / "data",
                    ignore=shutil.ignore_patterns(".complete"))
    done = subprocess.run([sys.executable, "-m", "skillprior.apps.train", "task=place",
                           "progress=false"], cwd=d, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    (folder,) = (d / "outputs" / "train").glob("*/*/*/place")
    return {"<run>": str(folder.parent.relative_to(d / "outputs" / "train"))}


def prepare_exports(d: Path, fx: dict) -> dict[str, str]:
    """The fake cut task file exported as the page's shell block does."""
    from skillprior.data.export import export_task

    cut = fx["fake_tasks"](tasks=["cut"]) / "cut.h5"
    export_task(cut, "robomimic", d / "cut_robomimic.hdf5", progress=False)
    export_task(cut, "lerobot", d / "cut_lerobot", progress=False)
    return {}


FRAMES_FOLDER = """
from skillprior.data.frames_folder import write_frames_folder
from skillprior.sim.tasks import get_task
from skillprior.sim.teach.demonstrator import Demonstrator

task = get_task("place")
demo, _, fr = Demonstrator(task, 0).demonstrate(1)
pic = fr.model_view[1]
write_frames_folder(
    "recordings/place_0",
    frames=[(t, f.depth, f.T_base_camera, j) for (t, f), j in zip(fr.frames, fr.joints)],
    model_view=(pic.depth, pic.T_base_camera, fr.model_view_joints),
    intrinsics=pic.intrinsics, time=demo.time, hand=fr.hand, held="o1",
    seeds={s: c[0] for s, c in fr.centres.items() if s != "o1"},
    objects={s: {"name": o.name, "role": o.role} for s, o in demo.objects.items()},
    joint_pos=demo.joint_pos, joint_names=demo.joint_names, task="place",
    skills=list(task.skills), segments={k: list(v) for k, v in demo.segments.items()})
"""


def prepare_frames_folder(d: Path, fx: dict) -> dict[str, str]:
    """A rendered place demonstration (seed 0, demo 1) written as recordings/place_0."""
    done = subprocess.run([sys.executable, "-c", FRAMES_FOLDER], cwd=d, capture_output=True,
                          text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    return {}


PAGES: dict[str, Page] = {
    "README.md": Page(
        "six fake task files (skillprior-fake) in outputs/data and `python -m "
        "skillprior.apps.train task=place` run on them; `<run>` is that run's folder",
        slow=True, prepare=prepare_trained_place, checks=(
            Check("skill.save(\"skill.pt\")",
                  "assert skill.components == ['x', 'y', 'z'] and res.selected.shape == "
                  "prior.shape\nassert float(theta.offset) < 0  # calibrated: below the "
                  "balanced set's rate\nimport os; assert os.path.isfile('skill.pt')\n"),
            Check("load_skill(f\"{SKILL_DIR}/skill.pt2\")",
                  "assert goal_offset.shape == (1, 3) and torch.isfinite(goal_offset).all()\n"
                  "assert len(phi) == len(info['features'])\n", prints=("'num_steps'",)),
        )),
    "docs/decisions.md": Page("empty", checks=(
        Check("PriorSpec(\"meta\", calibration=\"none\")",
              "assert PriorSpec('meta', calibration='none') == PAPER_META\n"
              "assert PriorSpec('meta').calibration == 'base_rate'\n"),)),
    "docs/demonstrations.md": Page("empty (the block writes push_box.h5)", checks=(
        Check("write_task(\"push_box.h5\", task)",
              "assert read_task('push_box.h5').demos[4].joint_names[-1] == 'arm_5'\n",
              prints=("{'push_to_target': (30, 89)}",)),)),
    "docs/formats.md": Page(
        "the fake cut task file exported as the page's shell block does: "
        "cut_robomimic.hdf5, cut_lerobot/", prepare=prepare_exports, checks=(
            Check("SequenceDataset(", prints=("(11, 512, 3) (11, 7)",)),
            Check("pq.read_table(", "assert points[first].shape[1:] == (512, 3)\n",
                  prints=(", 512, 3) fixed_size_list<element: float>[7]",)),
        )),
    "docs/learning_core.md": Page("empty", slow=True, checks=(
        Check("MCMC(CollapsedGibbs(ssvs_model)",
              "assert mcmc.get_samples()['gamma_prob'].mean(0).shape == (D, M, 1)\n",
              prints=("torch.Size([3, 42, 1])", "'flip_rate'")),)),
    "docs/tasks.md": Page("the `file` blocks (my_lab/make_block.py, my_lab/tasks.py) and an "
                          "empty my_lab/__init__.py, as the page says; its shell lines run "
                          "and compose them"),
    "docs/truth_free_perception.md": Page(
        "a place demonstration rendered in SAPIEN (seed 0, demo 1), written as the frames "
        "folder recordings/place_0", slow=True, prepare=prepare_frames_folder, checks=(
            Check("perceive_frames_folder(recording)",
                  "import os\nassert set(objects) >= {'o1', 'o2'}\n"
                  "assert os.path.isfile('outputs/data/place_recorded.h5')\n"),
            Check("write_frames_folder(", prints=("outputs/data/place_recorded.h5",)),
        )),
}


def python_blocks(page: str) -> list[Block]:
    return [b for b in ALL_BLOCKS if b.page == page and b.lang == "python"]


def test_every_page_with_python_blocks_says_how_it_is_prepared():
    with_blocks = {b.page for b in ALL_BLOCKS if b.lang == "python"}
    assert with_blocks <= set(PAGES), f"pages without a PAGES entry: {with_blocks - set(PAGES)}"
    assert set(PAGES) <= with_blocks, f"PAGES entries of no page: {set(PAGES) - with_blocks}"
    for page, spec in PAGES.items():
        run = [b for b in python_blocks(page) if b.marker is None]
        for check in spec.checks:
            hits = [b.id for b in run if check.after in b.code]
            assert len(hits) == 1, f"{page}: check after {check.after!r} matches {hits}"


# the process that runs a page's blocks: argv[1] the blocks (JSON), argv[2] the results
DRIVER = r'''
import contextlib, io, json, os, sys, traceback
blocks = json.load(open(sys.argv[1]))
ns, results, failed = {"__name__": "__main__"}, [], False

class Tee(io.StringIO):
    def write(self, s):
        sys.__stdout__.write(s)
        return super().write(s)

for b in blocks:
    if failed:
        results.append({"id": b["id"], "status": "not run: an earlier block failed", "out": ""})
        continue
    out = Tee()
    try:
        with contextlib.redirect_stdout(out):
            exec(compile("\n" * b["line"] + b["code"], b["page"], "exec"), ns)
            if b["check"]:
                exec(compile(b["check"], b["page"] + " (the test's check)", "exec"), ns)
        status = "ok"
    except BaseException:
        status, failed = traceback.format_exc(), True
    results.append({"id": b["id"], "status": status, "out": out.getvalue()})
    with open(sys.argv[2] + ".part", "w") as f:
        json.dump(results, f)
    os.replace(sys.argv[2] + ".part", sys.argv[2])
'''


@dataclass
class PageRun:
    """What running a page's Python blocks gave: per block id, status ("ok", a traceback or
    why it was not run) and what it printed."""

    results: dict[str, dict] = field(default_factory=dict)
    stderr: str = ""


def run_page(page: str, directory: Path, fixtures: dict) -> PageRun:
    """Prepare ``directory`` as :data:`PAGES` says and run the page's blocks there."""
    spec = PAGES[page]
    subs = spec.prepare(directory, fixtures)
    todo, used = [], set()
    for b in python_blocks(page):
        if b.marker and b.marker[0] == "file":
            path = directory / b.marker[1]
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(b.code)
            continue
        if b.marker:
            continue
        code = b.code
        for key, value in subs.items():
            used |= {key} if key in code else set()
            code = code.replace(key, value)
        check = "".join(c.code for c in spec.checks if c.after in b.code)
        todo.append({"id": b.id, "page": page, "line": b.line, "code": code, "check": check})
    assert used == set(subs), f"{page}: placeholders no block has: {set(subs) - used}"
    return run_blocks(todo, directory, spec.timeout)


def run_blocks(todo: list[dict], directory: Path, timeout: float) -> PageRun:
    """Run the blocks ``todo`` (``id``, ``page``, ``line``, ``code``, ``check``) in order in one
    fresh Python process in ``directory``; a block after a failed one is not run."""
    (directory / ".blocks.json").write_text(json.dumps(todo))
    out = directory / ".results.json"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    try:
        proc = subprocess.run([sys.executable, "-c", DRIVER, str(directory / ".blocks.json"),
                               str(out)], cwd=directory, capture_output=True, text=True,
                              timeout=timeout, env=env)
        ended, stderr = f"exit {proc.returncode}", proc.stderr
    except subprocess.TimeoutExpired as e:
        ended, stderr = f"killed after {timeout} s", (e.stderr or b"").decode(errors="replace")
    done = json.loads(out.read_text()) if out.is_file() else []
    run = PageRun({r["id"]: r for r in done}, stderr)
    for b in todo:
        run.results.setdefault(b["id"], {"status": f"not run: the process ended ({ended})",
                                         "out": ""})
    return run


@pytest.fixture(scope="module")
def page_runs(tmp_path_factory, fake_tasks):
    """``get(page) -> PageRun``, each page run once per test module."""
    cache: dict[str, PageRun] = {}

    def get(page: str) -> PageRun:
        if page not in cache:
            d = tmp_path_factory.mktemp(re.sub(r"\W", "_", page))
            cache[page] = run_page(page, d, {"fake_tasks": fake_tasks})
        return cache[page]

    return get


def _python_params():
    out = []
    for b in ALL_BLOCKS:
        if b.lang != "python":
            continue
        spec = PAGES.get(b.page)
        marks = [pytest.mark.slow] if spec is not None and spec.slow else []
        out.append(pytest.param(b, id=b.id, marks=marks))
    return out


@pytest.mark.parametrize("block", _python_params())
def test_a_python_block_runs(block, page_runs):
    assert block.page in PAGES, f"{block.page}: no PAGES entry says how to prepare it"
    if block.marker and block.marker[0] == "skip":
        pytest.skip(f"{block.id}: marked {block.marker[1]}")
    if block.marker and block.marker[0] == "file":
        compile(block.code, block.marker[1], "exec")
        used = [line for _, line in shell_lines(block.page)]
        module = block.marker[1].removesuffix(".py").replace("/", ".")
        assert any(block.marker[1] in x or module in x for x in used), (
            f"{block.id}: the file {block.marker[1]} is neither run nor imported by a shell line "
            f"of the page")
        return
    result = page_runs(block.page).results[block.id]
    assert result["status"] == "ok", f"{block.id} failed:\n{result['status']}\n" + \
        page_runs(block.page).stderr[-3000:]
    for check in PAGES[block.page].checks:
        if check.after in block.code:
            for text in check.prints:
                assert text in result["out"], f"{block.id} printed {result['out']!r}"


def test_the_runner_reports_each_block_and_stops_at_the_first_failure(tmp_path):
    todo = [{"id": "p.md:3", "page": "p.md", "line": 3, "code": "x = 2\nprint(x * 21)\n",
             "check": "assert x == 2\n"},
            {"id": "p.md:9", "page": "p.md", "line": 9, "code": "y = x + 1\nz = 1 / 0\n",
             "check": ""},
            {"id": "p.md:15", "page": "p.md", "line": 15, "code": "print('never')\n",
             "check": ""}]
    run = run_blocks(todo, tmp_path, 120)
    assert run.results["p.md:3"] == {"id": "p.md:3", "status": "ok", "out": "42\n"}
    failed = run.results["p.md:9"]["status"]
    assert "ZeroDivisionError" in failed and 'File "p.md", line 11' in failed  # the page's line
    assert run.results["p.md:15"]["status"].startswith("not run")
    todo[0]["check"] = "assert x == 3, 'the check'\n"
    assert "the check" in run_blocks(todo[:1], tmp_path, 120).results["p.md:3"]["status"]


# --------------------------------------------------------------------------------------------
# shell blocks: every command line checked without running its job
# --------------------------------------------------------------------------------------------

SHELL_PLACEHOLDERS = {
    "<your CPU partition>": "cpu",  # docs/cluster.md: a SLURM partition's name
}
"""Placeholders of the shell blocks and what the test puts in their place."""


def shell_lines(page: str) -> list[tuple[Block, str]]:
    """(block, command) per command of the page's shell blocks: comments dropped, ``\\``
    continuations joined, ``a && b`` split, a console block's ``$ `` lines only."""
    out = []
    for b in ALL_BLOCKS:
        if b.page != page or b.lang not in SHELL:
            continue
        text = b.code.replace("\\\n", " ")
        for raw in text.splitlines():
            if b.lang == "console":
                if not raw.startswith("$ "):
                    continue
                raw = raw[2:]
            for key, value in SHELL_PLACEHOLDERS.items():
                raw = raw.replace(key, value)
            words = shlex.split(raw, comments=True)
            while words:
                cut = words.index("&&") if "&&" in words else len(words)
                out.append((b, shlex.join(words[:cut])))
                words = words[cut + 1:]
    return out


def console_scripts() -> dict[str, str]:
    """Installed command → ``module:function`` (pyproject.toml's [project.scripts])."""
    return tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]


def make_targets() -> set[str]:
    targets = set()
    for line in (REPO / "Makefile").read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9_.$()/ -]+?)\s*:(?!=)", line)
        if m and not line.startswith(("\t", "#")):
            targets |= {t for t in m[1].split() if not t.startswith(".")}
    return targets


class _Parsed(Exception):
    """Raised by the patched ``parse_args`` once the app's own parser accepted the flags."""


@contextlib.contextmanager
def _parse_only():
    parse = argparse.ArgumentParser.parse_args

    def parse_and_stop(self, args=None, namespace=None):
        raise _Parsed(parse(self, args, namespace))

    with mock.patch.object(argparse.ArgumentParser, "parse_args", parse_and_stop):
        yield


def parse_flags(run: Callable[[], object], what: str) -> argparse.Namespace:
    """The namespace ``run``'s argparse parser makes of its arguments; stops it there."""
    err = io.StringIO()
    with _parse_only(), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            run()
        except _Parsed as parsed:
            return parsed.args[0]
        except SystemExit as e:
            raise AssertionError(f"{what}: refused its flags (exit {e.code}): "
                                 f"{err.getvalue()[-2000:]}") from e
    raise AssertionError(f"{what}: never parsed its flags with argparse")


def hydra_config_name(module: str) -> str | None:
    """The ``config_name`` of the module's ``@hydra.main``, None for an argparse app."""
    source = Path(importlib.util.find_spec(module).origin).read_text()
    m = re.search(r"@hydra\.main\([^)]*config_name=\"(\w+)\"", source)
    return m[1] if m else None


def compose_overrides(module: str, config_name: str, overrides: list[str],
                      multirun: bool) -> int:
    """Compose the app's config with ``overrides`` (each combination of a multirun's sweeps),
    resolving the job's interpolations and the run (or sweep) folder; returns how many."""
    from hydra import compose, initialize_config_module
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.hydra_config import HydraConfig
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.singleton import Singleton
    from omegaconf import OmegaConf

    from skillprior.runs.task_configs import register

    importlib.import_module(module)  # the app's resolvers (e.g. the train run folder's name)
    register()
    if multirun:
        parsed = OverridesParser.create().parse_overrides(overrides)
        combos = [c for batch in BasicSweeper.split_arguments(parsed, None) for c in batch]
    else:
        combos = [overrides]
    state = copy.deepcopy(Singleton.get_state())
    try:
        with warnings.catch_warnings():
            # the launcher plugins' schemas (Hydra 1.3 warns that it matches them; the apps too)
            warnings.filterwarnings("ignore", message=r"(?s).*validated against ConfigStore schema")
            for combo in combos:
                with initialize_config_module("skillprior.conf", version_base="1.3"):
                    cfg = compose(config_name, list(combo), return_hydra_config=True)
                    HydraConfig.instance().set_config(cfg)
                    # the run (or sweep) folder and the job's values, interpolations resolved
                    OmegaConf.select(cfg, "hydra.sweep.dir" if multirun else "hydra.run.dir",
                                     throw_on_missing=True)
                    job = OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"])
                    OmegaConf.to_container(job, resolve=True, throw_on_missing=True)
    finally:
        Singleton.set_state(state)
    return len(combos)


def check_app(module: str, words: list[str]) -> str:
    """Check ``python -m <module> <words>`` without running the job; what was checked."""
    name = hydra_config_name(module)
    if name is None:  # an argparse app: its main(argv) parses the flags
        main = importlib.import_module(module).main
        hydra_overrides = []
        if module.endswith("execution_seeds") and "--" in words:  # the experiment's overrides
            k = words.index("--")
            hydra_overrides, words = words[k + 1:], words[:k]
        parse_flags(lambda: main(list(words)), module)
        if hydra_overrides:  # each seed's run: skillprior.runs.seeds.run_seed's command
            compose_overrides("skillprior.apps.experiment", "experiment",
                              ["experiment=execution", "seed=0", *hydra_overrides], False)
        return "flags parsed"
    multirun = any(w in ("-m", "--multirun") for w in words)
    overrides = [w for w in words if w not in ("-m", "--multirun", "--resolve")]
    if "--cfg" in overrides:  # Hydra's own flag: show the config (job, hydra or all)
        k = overrides.index("--cfg")
        assert overrides[k + 1:k + 2] in (["job"], ["hydra"], ["all"]), f"{module}: --cfg what?"
        del overrides[k:k + 2]
    flags = [w for w in overrides if w.startswith("-")]
    assert not flags, f"{module}: flags the test does not check: {flags}"
    n = compose_overrides(module, name, overrides, multirun)
    return f"composed ({n} run{'s' if n > 1 else ''})"


def check_line(line: str, cwd: Path, env: dict[str, str]) -> str:
    """Check one shell command (see the module's docstring); returns what was checked."""
    words = shlex.split(line)
    head, rest = words[0], words[1:]
    scripts = console_scripts()
    if head in scripts:
        return check_app(scripts[head].split(":")[0], rest)
    if head == "python" and rest[:1] == ["-m"] and rest[1].startswith("skillprior.apps."):
        return check_app(rest[1], rest[2:])
    if head == "make":
        wanted = [w for w in rest if "=" not in w and not w.startswith("-")]
        missing = set(wanted) - make_targets()
        assert wanted and not missing, f"make: no target {sorted(missing)} in the Makefile"
        return "make targets exist"
    python = head in ("python", "python3") or head.endswith("/python")  # .venv/bin/python
    if python and rest and rest[0].startswith("scripts/"):
        script = REPO / rest[0]
        assert script.is_file(), f"{rest[0]} does not exist"
        assert "argparse" in script.read_text(), f"{rest[0]}: its flags are not argparse's"
        with mock.patch.object(sys, "argv", [str(script), *rest[1:]]):
            parse_flags(lambda: runpy.run_path(str(script), run_name="__main__"), rest[0])
        return "flags parsed"
    if head == "export":
        name, _, value = rest[0].partition("=")
        value = value.replace("$PWD", str(cwd))
        if name == "PYTHONPATH" and env.get(name):  # the package under test stays importable
            value += os.pathsep + env[name]
        env[name] = value
        return "exported"
    if python and rest and (rest[0] == "-c" or (cwd / rest[0]).is_file()):
        done = subprocess.run([sys.executable, *rest], cwd=cwd, env=env, capture_output=True,
                              text=True, timeout=600)
        assert done.returncode == 0, f"{line}: {done.stderr[-3000:]}"
        return "ran"
    raise AssertionError(f"a shell line the test does not know how to check: {line!r}")


def prepare_shell_directory(page: str, d: Path) -> None:
    """The page's `file` blocks written to ``d`` (and the packages' ``__init__.py``)."""
    for b in python_blocks(page):
        if b.marker and b.marker[0] == "file":
            path = d / b.marker[1]
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(b.code)
            (path.parent / "__init__.py").touch()


@pytest.fixture(scope="module")
def shell_checks(tmp_path_factory):
    """``get(page) -> {k: "what was checked" | the error}`` for the page's k-th command: its lines
    checked in order, in a directory holding its `file` blocks, first the lines that run
    those files (the page's later commands import them)."""
    cache: dict[str, dict] = {}

    def get(page: str) -> dict:
        if page in cache:
            return cache[page]
        from skillprior.sim.tasks import registry

        d = tmp_path_factory.mktemp("shell_" + re.sub(r"\W", "_", page))
        prepare_shell_directory(page, d)
        env = {**os.environ, "MPLBACKEND": "Agg"}
        lines = list(enumerate(shell_lines(page)))
        runs_files = [(k, (b, x)) for k, (b, x) in lines if x.startswith("python ")
                      and (d / shlex.split(x)[1]).is_file()]
        results = {}
        modules = set(sys.modules)
        with mock.patch.object(sys, "path", [str(d), *sys.path]), \
                mock.patch.object(registry, "_RESOLVED", {}):
            old = os.getcwd()
            os.chdir(d)
            try:
                for k, (_, x) in [*runs_files, *[t for t in lines if t not in runs_files]]:
                    try:
                        results[k] = check_line(x, d, env)
                    except Exception as err:  # reported by the line's test
                        results[k] = err
            finally:
                os.chdir(old)
                for name in set(sys.modules) - modules:  # the page's own modules (my_lab)
                    if (getattr(sys.modules[name], "__file__", None) or "").startswith(str(d)):
                        del sys.modules[name]
        cache[page] = results
        return results

    return get


def _shell_params():
    return [pytest.param(page, k, id=f"{b.id} {line[:60]}")
            for page in pages() for k, (b, line) in enumerate(shell_lines(page))]


@pytest.mark.parametrize("page, k", _shell_params())
def test_a_shell_line_is_a_valid_command(page, k, shell_checks):
    outcome = shell_checks(page).get(k)
    if isinstance(outcome, Exception):
        raise outcome
    assert outcome, f"{page}: command {k} ({shell_lines(page)[k][1]!r}) was not checked"


# --------------------------------------------------------------------------------------------
# commands quoted in the prose: `skillprior-<app> ...` and `python -m skillprior.apps.<app> ...`
# --------------------------------------------------------------------------------------------

INLINE_PLACEHOLDERS = {
    "<file or dir>": "outputs/data",  # a task file or a folder of them
    "<run_dir>": "outputs/run",       # a run's or a sweep's folder
    "<file>": "push_box.h5",          # a task file
    "DIR": "outputs/dir",             # a folder
}
"""Placeholders of the commands quoted in the prose, and what the test puts in their place (a
quoted command elided with ``...`` or ``…`` is not checked)."""

INLINE = re.compile(r"`((?:skillprior-[a-z-]+|python -m skillprior\.apps\.[a-z_]+) [^`\n]+)`")


def inline_commands() -> list[tuple[str, str]]:
    """(``page:line``, command) per command quoted in a page's prose (not in a code block)."""
    out = []
    for page in pages():
        fenced = {b.line + k for b in read_blocks(page) for k in range(b.code.count("\n") + 2)}
        for n, text in enumerate((REPO / page).read_text().splitlines(), 1):
            if n in fenced:
                continue
            for cmd in INLINE.findall(text):
                if "..." in cmd or "…" in cmd:
                    continue
                for key, value in INLINE_PLACEHOLDERS.items():
                    cmd = re.sub(rf"(?<![\w<]){re.escape(key)}(?![\w>])", value, cmd)
                out.append((f"{page}:{n}", cmd))
    return out


@pytest.mark.parametrize("where, line", [pytest.param(w, x, id=f"{w} {x[:60]}")
                                         for w, x in inline_commands()])
def test_a_command_quoted_in_the_prose_is_valid(where, line, tmp_path):
    from skillprior.sim.tasks import registry

    assert "<" not in line, f"{where}: a placeholder INLINE_PLACEHOLDERS lacks: {line}"
    if "my_lab" in line:  # docs/tasks.md's plug-in task: its files written as the page says
        prepare_shell_directory("docs/tasks.md", tmp_path)
        done = subprocess.run([sys.executable, "my_lab/make_block.py"], cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
    modules = set(sys.modules)
    with mock.patch.object(sys, "path", [str(tmp_path), *sys.path]), \
            mock.patch.object(registry, "_RESOLVED", {}):
        try:
            check_line(line, tmp_path, dict(os.environ))
        finally:
            for name in set(sys.modules) - modules:
                if (getattr(sys.modules[name], "__file__", None) or "").startswith(str(tmp_path)):
                    del sys.modules[name]


# --------------------------------------------------------------------------------------------
# the checker refuses what has drifted
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("line, message", [
    ("python -m skillprior.apps.train task=pour prior.calibrationx=none", "prior.calibrationx"),
    ("skillprior-experiment experiment=feature_selectio", "feature_selectio"),
    ("python -m skillprior.apps.experiment -m prior=meta,unifrm seed='range(2)'", "unifrm"),
    ("python -m skillprior.apps.experiment -m hydra/launcher=submitit_slurm "
     "hydra.launcher.partitin=cpu", "partitin"),
    ("skillprior-export data=cut.h5 format=robomimic", "Missing mandatory value: out"),
    ("skillprior-fake --out fake --n-per-sets 2", "--n-per-sets"),
    ("skillprior-execution-seeds --seeds 0 1 -- experiment.executionz=1", "executionz"),
    ("skillprior-results", "sources"),
    ("make tests", "tests"),
    ("python scripts/bench_power.py --problemz 3", "--problemz"),
    ("python scripts/no_such_script.py", "does not exist"),
    ("pip install skillprior", "does not know"),
])
def test_the_checks_refuse_a_drifted_command(line, message, tmp_path):
    with pytest.raises(Exception, match=re.escape(message)):
        check_line(line, tmp_path, dict(os.environ))


def test_the_checks_accept_a_multirun_and_count_its_runs(tmp_path):
    line = "python -m skillprior.apps.experiment -m prior=meta,uniform seed='range(3)'"
    assert check_line(line, tmp_path, dict(os.environ)) == "composed (6 runs)"
    assert check_line("skillprior-fake --out fake", tmp_path, dict(os.environ)) == "flags parsed"
    line = ("skillprior-execution-seeds --jobs 2 -- 'task.tasks=[place,push]' "
            "experiment.executions=1")
    assert check_line(line, tmp_path, dict(os.environ)) == "flags parsed"
    assert not (tmp_path / "fake").exists()  # parsed, not run

"""Generate the demonstration datasets of the six tasks (or of a plug-in task).

The app is :mod:`skillprior.apps.generate` (``python -m skillprior.apps.generate task=place
seed=0``); what it does is importable here without Hydra:

* ``generate_task(task, seed, n_per_set=5, ..., perception=None) -> TaskData``: 3 object sets
  × ``n_per_set`` demonstrations of one task
  (:class:`~skillprior.sim.teach.demonstrator.Demonstrator`);
* ``write_tasks(tasks, seed, out, ...) -> list[Path]``: generate and write one HDF5 file per
  task (:func:`~skillprior.data.write_task`, atomic);
* the head Kinect during each demo (``sim.demonstrator.perceive``, on by default, at
  ``kinect_hz``): its frames go to ``perception`` (the app's
  :func:`skillprior.apps.generate.perceive`), so every demo also holds its frames,
  single-view models and tracked poses (:mod:`skillprior.perception.head_kinect`); the 4-view
  fused models and the true poses stay beside them (``skillprior.data.views.select_inputs``
  picks either). The log line of each task says how many of its seconds the perception took;
* ``demo_seed(seed, task, object_set, index) -> int``: the seed of one demonstration (a numpy
  ``SeedSequence`` of the run's seed, the task's name key (:func:`skillprior.names.name_key`,
  a hash of the name), the set and the index), so every demo can be redone alone and tasks do
  not share random streams, whatever tasks exist.

Seeds are integers >= 0 (``ValueError`` naming ``seed`` otherwise). Every output file's
directory is created and checked writable (a temporary file made and removed there) before the
first demonstration is generated, so an unwritable ``out`` fails in a second, not after the run.

The file's ``TaskData.relevance`` holds the ground truth (skill → component → terms); its
``attrs`` hold the full rules (offsets, noise), the object sets (catalogue names and size
overrides), the task-frame convention, the relevance fractions, the demonstrator's settings, the
static environment (``attrs["environment"]``: the table as an axis-aligned box in ``base_link``,
see :mod:`skillprior.perception.environment`) and, per demo, the rule's goal, the demonstrated
goal, the success check's numbers and how many layouts were rejected.
"""

from __future__ import annotations

import logging
import os
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from skillprior.cores import SINGLE_THREADED, environment
from skillprior.data import TaskData, write_task
from skillprior.names import name_key
from skillprior.sim.tasks import TASK_NAMES, Task, get_task, relevance_fraction
from skillprior.sim.tasks.registry import task_name, task_spec
from skillprior.sim.teach.demonstrator import Demonstrator, DemonstratorConfig, Perception

log = logging.getLogger(__name__)

GENERATOR = "skillprior.sim.generate"
"""The ``generator.module`` attribute of the files this generator writes (a stable tag, not a
module path)."""
DEFAULT_OUT_DIR = Path("outputs/data")
TASK_FRAME = (
    "Features of a skill with segment (s, e): every ground-truth part (ObjectTrack.points with "
    "gt_part) at the object's pose at step s, mapped to base_link; axis-aligned box; "
    "pos = box centre - hand_pos[s], len = box extent. The demonstrated goal of the skill is "
    "hand_pos[e] - hand_pos[s]; per component it equals the rule's sum of coef * feature plus "
    "its offset, within the rule's bound (noise)."
)


def _is_int(v: Any) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)


def check_seed(seed: Any, name: str = "seed") -> int:
    """``seed`` as a Python int, or ``ValueError`` naming ``name`` unless an integer >= 0."""
    if not _is_int(seed) or seed < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {seed!r}")
    return int(seed)


def check_flag(value: Any, name: str) -> bool:
    """``value`` as a Python bool, or ``ValueError`` naming ``name`` unless it is true or false
    (a misspelt ``false`` on the command line arrives as a string, which ``bool`` reads as
    true)."""
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be true or false, got {value!r}")
    return bool(value)


def demo_seed(seed: int, task: str, object_set: int, index: int) -> int:
    """The seed (a non-negative int64) of demonstration ``index`` of ``object_set`` of the task
    named ``task`` (its name, not a spec: the stream is keyed by :func:`name_key`)."""
    seed = check_seed(seed)
    if not isinstance(task, str) or not task:
        raise ValueError(f"task must be a task's name, got {task!r}")
    for name, v in (("object_set", object_set), ("index", index)):
        if not _is_int(v) or v < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
    ss = np.random.SeedSequence(entropy=seed,
                                spawn_key=(name_key(task), int(object_set), int(index)))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def generate_task(
    task: str | Task,
    seed: int = 0,
    n_per_set: int = 5,
    object_sets: Sequence[int] | None = None,
    config: DemonstratorConfig | None = None,
    png_dir: str | Path | None = None,
    progress: bool = True,
    perception: Perception | None = None,
) -> TaskData:
    """Demonstrations of one task (a name, a spec or a :class:`Task`): ``n_per_set`` per object
    set (default every set of the task).

    ``png_dir``: write the first and last frame of each set's first demo there (head Kinect
    colour image and depth cloud). ``progress``: a tqdm bar over the demos. ``perception``:
    what the robot perceives of each demo from its head-Kinect frames (needed with
    ``config.perceive``; :func:`skillprior.apps.generate.perceive`).
    """
    from tqdm import tqdm

    seed = check_seed(seed)
    task = get_task(task) if isinstance(task, str) else task
    task.check()
    config = config or DemonstratorConfig()
    if isinstance(n_per_set, bool) or not isinstance(n_per_set, int) or n_per_set < 1:
        raise ValueError(f"n_per_set must be an integer >= 1, got {n_per_set!r}")
    n_sets = len(task.object_sets)
    sets = list(range(n_sets)) if object_sets is None else list(object_sets)
    bad = [k for k in sets if isinstance(k, bool) or not isinstance(k, int)
           or not 0 <= k < n_sets]
    if bad or not sets or len(set(sets)) != len(sets):
        raise ValueError(f"object_sets must be distinct indices in 0..{n_sets - 1} of task "
                         f"{task.name!r}'s object sets, got {list(object_sets)}")
    if config.perceive and perception is None:
        raise ValueError("config.perceive needs a perception of the head Kinect's frames "
                         "(skillprior.apps.generate.perceive)")
    if png_dir is not None:
        check_writable(Path(png_dir) / "probe.png", "png_dir")
    bar = tqdm(total=len(sets) * n_per_set, desc=task.name, unit="demo", disable=not progress)
    demos, infos = [], []
    environment = None
    perception_s = []
    start = time.perf_counter()
    for k in sets:
        teacher = Demonstrator(task, k, config)
        environment = teacher.environment  # the same table for every object set
        for i in range(n_per_set):
            s = demo_seed(seed, task.name, k, i)
            demo, info, _ = teacher.demonstrate(s, perception)
            demos.append(demo)
            record = info.as_dict()
            perception_s.append(record.pop("perception_s"))  # a wall time: not in the file
            infos.append({"object_set": k, "index": i, **record})
            if png_dir is not None and i == 0:
                for which, t in (("first", 0), ("last", len(demo.time) - 1)):
                    teacher.save_png(demo, t, Path(png_dir) / f"{task.name}_set{k}_{which}.png",
                                     title=f"{task.name}, object set {k}, demo 0: {which} frame")
            bar.update()
    bar.close()
    elapsed = time.perf_counter() - start
    log.info("%s: %d demos in %.1f s, of which the head Kinect's perception %.1f s (median "
             "%.1f s per demo)", task.name, len(demos), elapsed, sum(perception_s),
             float(np.median(perception_s)))
    attrs: dict[str, Any] = {
        "generator": {"module": GENERATOR, "n_per_set": n_per_set,
                      "object_sets": sets, "demonstrator": config.as_dict()},
        "rules": {skill: task.rules[skill].describe() for skill in task.skills},
        "object_sets": [task.object_sets[k].describe() for k in range(len(task.object_sets))],
        "part_names": {slot: list(p) for slot, p in task.part_names.items()},
        "affordance_parts": {slot: {n: list(v) for n, v in task.affordance_parts.get(slot, {})
                                    .items()} for slot in task.task_part_names},
        "task_frame": TASK_FRAME,
        # static surfaces (the table) in base_link, interaction partners without parts
        "environment": environment,
        "relevance_fraction": {
            "catalogue": relevance_fraction([task.name], "catalogue"),
            "paper": relevance_fraction([task.name], "paper"),
        },
        "demos": infos,
    }
    return TaskData(task=task.name, skills=list(task.skills), demos=demos,
                    relevance=task.relevance(), seed=int(seed), attrs=attrs)


def task_paths(tasks: Iterable[str], out: str | Path | None) -> list[tuple[str, Path]]:
    """(task, file) of each task: ``out`` itself (one task, a .h5 path), ``<out>/<task>.h5``
    (a directory) or ``outputs/data/<task>.h5`` (None)."""
    tasks = list(tasks)
    if out is None:
        return [(t, DEFAULT_OUT_DIR / f"{t}.h5") for t in tasks]
    out = Path(out)
    if len(tasks) == 1 and out.suffix in (".h5", ".hdf5"):
        return [(tasks[0], out)]
    if out.suffix in (".h5", ".hdf5"):
        raise ValueError(f"out={out} is a file, but {len(tasks)} tasks are generated: give a "
                         "directory (each task is written to <out>/<task>.h5)")
    return [(t, out / f"{t}.h5") for t in tasks]


def check_writable(path: str | Path, name: str = "out") -> Path:
    """Create ``path``'s directory and check that a file can be written there (a temporary
    file is made and removed), or raise ``OSError`` naming ``name``; ``path`` as a Path."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{name}: {path} is a directory, expected a file path")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".probe")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise type(err)(err.errno, f"{name}: cannot write {path} (its directory "
                                   f"{path.parent} is not a writable directory: "
                                   f"{err.strerror or err})") from err
    return path


def _generate_and_write(task: str, path: Path, seed: int, kwargs: dict[str, Any]
                        ) -> tuple[Path, float]:
    start = time.perf_counter()
    written = write_task(path, generate_task(task, seed, **kwargs))
    return written, time.perf_counter() - start


def write_parallel(targets: list[tuple[str, Path]], seed: int, jobs: int,
                    kwargs: dict[str, Any]) -> list[Path]:
    """Each task in its own process (spawned, one thread each;
    :data:`skillprior.cores.SINGLE_THREADED`), at
    most ``jobs`` at a time; every task's demos and file are those of a sequential run."""
    import concurrent.futures
    import multiprocessing

    with environment(SINGLE_THREADED):  # the workers inherit it when they start
        with concurrent.futures.ProcessPoolExecutor(
                max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [pool.submit(_generate_and_write, task_spec(name), path, seed, kwargs)
                       for name, path in targets]  # a spec a fresh process resolves
            written = []
            for (name, _), future in zip(targets, futures, strict=True):
                path, seconds = future.result()
                log.info("wrote %s (%s, %.1f s in its worker)", path, name, seconds)
                written.append(path)
    return written


def write_tasks(tasks: str | Iterable[str], seed: int = 0, out: str | Path | None = None,
                jobs: int = 1, **kwargs) -> list[Path]:
    """Generate each task (``"all"`` for the six; a name or a spec each,
    :func:`skillprior.sim.tasks.resolve_task`) and write ``<out>`` / ``<out>/<name>.h5``
    (default ``outputs/data/<name>.h5``); ``kwargs`` go to :func:`generate_task`. The seed and
    every output path are checked before anything is generated. ``jobs`` > 1: the tasks in
    that many processes at once (:func:`write_parallel`; the same files)."""
    specs = list(TASK_NAMES) if tasks == "all" else [tasks] if isinstance(tasks, str) \
        else list(tasks)
    names = [task_name(t) for t in specs]  # TaskSpecError (a ValueError) naming a bad one
    seed = check_seed(seed)
    targets = task_paths(names, out)
    for _, path in targets:
        check_writable(path)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
    if jobs > 1 and len(targets) > 1:
        return write_parallel(targets, seed, min(jobs, len(targets)), kwargs)
    written = []
    for name, path in targets:
        data = generate_task(name, seed, **kwargs)
        written.append(write_task(path, data))
        log.info("wrote %s", path)
    return written


def _config(cfg) -> DemonstratorConfig:
    known = {f.name for f in fields(DemonstratorConfig)}
    given = dict(cfg or {})
    unknown = sorted(set(given) - known)
    if unknown:
        raise ValueError(f"unknown demonstrator settings {unknown}; known: {sorted(known)}")
    return DemonstratorConfig(**given)


def sim_settings(sim: Mapping[str, Any] | None) -> dict[str, Any]:
    """:func:`generate_task`'s keyword arguments from a ``conf/sim/`` config (None: defaults):
    ``n_per_set``, ``object_sets``, ``config`` (the :class:`DemonstratorConfig`)."""
    sim = dict(sim or {})
    unknown = sorted(set(sim) - {"n_per_set", "object_sets", "demonstrator"})
    if unknown:
        raise ValueError(f"unknown sim settings {unknown}; known: n_per_set, object_sets, "
                         "demonstrator")
    sets = sim.get("object_sets")
    n_per_set = sim.get("n_per_set", 5)
    if not _is_int(n_per_set) or n_per_set < 1:
        raise ValueError(f"sim.n_per_set must be an integer >= 1, got {n_per_set!r}")
    if sets is not None and (isinstance(sets, str | bytes) or not isinstance(sets, Iterable)
                             or not all(_is_int(k) for k in sets)):
        raise ValueError(f"sim.object_sets must be a list of integers or null, got {sets!r}")
    return {"n_per_set": int(n_per_set),
            "object_sets": None if sets is None else [int(k) for k in sets],
            "config": _config(sim.get("demonstrator"))}


def simulated(data: TaskData) -> bool:
    """Whether ``data`` was written by this generator (not by other code or a real robot)."""
    made = data.attrs.get("generator")
    return isinstance(made, Mapping) and made.get("module") == GENERATOR


def made_with(data: TaskData, seed: int, settings: Mapping[str, Any],
              use_truth: bool | None = None) -> bool:
    """Whether ``data`` was generated with ``seed`` and :func:`sim_settings`' ``settings``, and
    (``use_truth`` not None, a perceived file) perceived in that mode: every demo's head-Kinect
    perception with (True) or without (False) the simulator's truth."""
    made = data.attrs.get("generator") or {}
    task = get_task(data.task)
    sets = settings["object_sets"]
    sets = list(range(len(task.object_sets))) if sets is None else list(sets)
    same = (data.seed == int(seed) and made.get("n_per_set") == settings["n_per_set"]
            and list(made.get("object_sets") or []) == sets
            and made.get("demonstrator") == settings["config"].as_dict())
    if same and use_truth is not None and settings["config"].perceive:
        # files from before the mode was recorded were perceived with the truth
        same = all(d.kinect is not None
                   and bool(d.kinect.settings.get("use_truth", True)) == bool(use_truth)
                   for d in data.demos)
    return same

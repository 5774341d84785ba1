"""Session-wide test settings and the data sets the suite shares.

* Part extractions are cached under a temporary directory, not the user's ``~/.cache``.
* Under pytest-xdist (``make test`` runs ``-n`` workers): each worker gets ``cores // workers``
  threads in numba, torch and BLAS (:func:`skillprior.runs.threads.limit_threads`), so
  two workers do not run four busy threads on two cores; and the controller compiles the
  numba sweeps once before the workers start (numba's on-disk cache), instead of every worker
  compiling them at once.
* :class:`SharedData` builds each data set once per run, whichever worker asks first (a file
  lock in the run's base temporary directory, which every worker shares), and hands out its
  path. Shared files are read-only by contract: their SHA-256 is taken when built and checked
  again when the session ends, and a test that changed one fails the run. A test that must
  change a file copies it first.

The data sets (fixtures below): the fake task files by size (:func:`fake_tasks`), rendered task
files by task, seed, demos and perception (:func:`rendered_task`).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

# --------------------------------------------------------------------------------------------
# workers: thread budgets and numba compiled once
# --------------------------------------------------------------------------------------------


def _xdist_workers(config) -> int:
    """How many xdist workers this run starts (0 without xdist)."""
    n = getattr(config.option, "numprocesses", None)
    if not n or getattr(config.option, "dist", "no") == "no":
        return 0
    return int(n)


def _compile_numba_sweeps() -> None:
    """Run each SSVS kernel once on a tiny batch so numba writes its on-disk cache."""
    import numpy as np

    from skillprior.ssvs import select_features

    rng = np.random.default_rng(0)
    phi, w, p = rng.normal(size=(2, 4, 6)), rng.normal(size=(2, 6, 5)), np.full((2, 4), 0.3)
    for kernel in ("collapsed", "collapsed_per_problem", "paper"):
        select_features(phi, w, p, num_samples=4, warmup=2, num_chains=1, kernel=kernel, seed=0)


def pytest_configure(config):
    worker_count = os.environ.get("PYTEST_XDIST_WORKER_COUNT")
    if worker_count:  # in a worker
        from skillprior.cores import available_cores
        from skillprior.runs.threads import limit_threads

        limit_threads(max(1, available_cores() // int(worker_count)))
    elif _xdist_workers(config) > 0 and not config.option.collectonly:
        _compile_numba_sweeps()


# Test files that take longest under `make test` (measured with --junitxml), started first so
# that the workers finish together (`--dist loadfile` hands out files in collection order).
# test_tasks and test_world_priors render the six tasks' shared files in opposite orders.
LONGEST_FIRST = ("test_tasks.py", "test_world_priors.py", "test_physical.py", "test_generate.py",
                 "test_bench_pipeline.py", "test_skill_program.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONGEST_FIRST)))  # stable


# --------------------------------------------------------------------------------------------
# data sets built once per run
# --------------------------------------------------------------------------------------------


def _digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


class SharedData:
    """Data sets built once per test run, keyed by name, shared by every xdist worker."""

    DONE = ".complete"

    def __init__(self, root: Path):
        self.root = root
        self.root.mkdir(parents=True, exist_ok=True)
        self._handed_out: dict[str, dict[str, str]] = {}

    def get(self, key: str, build: Callable[[Path], object]) -> Path:
        """The directory of data set ``key``; ``build(directory)`` fills it the first time."""
        from filelock import FileLock

        target = self.root / key
        with FileLock(str(self.root / f"{key}.lock")):
            if not (target / self.DONE).is_file():
                if target.exists():  # a build that failed part-way
                    shutil.rmtree(target)
                work = Path(tempfile.mkdtemp(dir=self.root, prefix=f".{key}."))
                build(work)
                (work / self.DONE).write_text(key)
                work.rename(target)
        if key not in self._handed_out:
            self._handed_out[key] = _digest(target)
        return target

    def changed(self) -> list[str]:
        """The handed-out files whose content is no longer what it was."""
        out = []
        for key, before in self._handed_out.items():
            after = _digest(self.root / key)
            out += [f"{key}/{name}" for name in sorted(set(before) | set(after))
                    if before.get(name) != after.get(name)]
        return out


@pytest.fixture(scope="session")
def shared_data(tmp_path_factory) -> SharedData:
    base = tmp_path_factory.getbasetemp()  # an xdist worker's is <run's base>/popen-gw<i>
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared-data"
    shared = SharedData(root)
    yield shared
    changed = shared.changed()
    if changed:
        pytest.fail(f"tests changed shared data sets (copy them before writing): {changed}")


@pytest.fixture(autouse=True, scope="session")
def _part_cache_in_tmp(tmp_path_factory):
    """Part extractions are cached under a temporary directory, not the user's ~/.cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv("SKILLPRIOR_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


@pytest.fixture(scope="session")
def fake_tasks(shared_data) -> Callable[..., Path]:
    """``fake_tasks(n_per_set=5, seed=0, tasks=None) -> directory`` of fake task files
    (``<task>.h5``, :func:`skillprior.sim.fake.write_fake_tasks`; all six by default)."""

    def get(n_per_set: int = 5, seed: int = 0, tasks: Sequence[str] | None = None) -> Path:
        from skillprior.sim import fake

        names = tuple(tasks or fake.TASK_NAMES)
        key = f"fake-n{n_per_set}-s{seed}-{'-'.join(names)}"
        return shared_data.get(key, lambda d: fake.write_fake_tasks(
            d, tasks=names, seed=seed, n_per_set=n_per_set))

    return get


@pytest.fixture(scope="session")
def rendered_task(shared_data) -> Callable[..., Path]:
    """``rendered_task(task, seed=0, n_per_set=1, object_sets=None, perceive=False) -> file``:
    a task file rendered in SAPIEN by the demonstrator (:func:`skillprior.sim.teach.generate.
    generate_task`). ``perceive``: with the head Kinect's frames, models and tracked poses
    (:func:`skillprior.apps.generate.perceive`; the demonstrations are the same either way)."""

    def get(task: str, seed: int = 0, n_per_set: int = 1,
            object_sets: Sequence[int] | None = None, perceive: bool = False) -> Path:
        from skillprior.apps.generate import perceive as perceive_frames
        from skillprior.data import write_task
        from skillprior.sim.teach.demonstrator import DemonstratorConfig
        from skillprior.sim.teach.generate import generate_task

        sets = "all" if object_sets is None else "-".join(map(str, object_sets))
        key = f"render-{task}-s{seed}-n{n_per_set}-sets{sets}-{'kinect' if perceive else 'plain'}"

        def build(d: Path) -> None:
            data = generate_task(task, seed=seed, n_per_set=n_per_set,
                                 object_sets=None if object_sets is None else list(object_sets),
                                 config=DemonstratorConfig(perceive=perceive), progress=False,
                                 perception=perceive_frames)
            write_task(d / f"{task}.h5", data)

        return shared_data.get(key, build) / f"{task}.h5"

    return get


# --------------------------------------------------------------------------------------------
# the place executions in PhysX that test_execution.py and test_physical.py assert on
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def place_physx(shared_data) -> dict[str, tuple]:
    """``{"rule" | "displaced": (outcome, physics_steps, strip)}``: the place rule (2.6 s) and
    the rule with its goal 5 cm further along x (:func:`skillprior.skill.plan.displace_goal`)
    executed in PhysX (mesh clouds) in the first new place scene of seed 0: the skill's
    :class:`~skillprior.sim.execute.executor.SkillOutcome`, the execution's physics steps and its
    strip
    PNG (:meth:`~skillprior.sim.execute.executor.Executor.save_strip`)."""
    import dataclasses
    import json

    from skillprior.sim.execute.executor import SkillOutcome

    def build(d: Path) -> None:
        from skillprior.experiments.execution import execution_seed
        from skillprior.sim.execute.controls import rule_skill
        from skillprior.sim.execute.executor import ExecutionConfig, Executor
        from skillprior.skill.plan import SkillPlan, displace_goal

        ex = Executor("place", ExecutionConfig(clouds="mesh", png=False, physics=True))
        scene = ex.prepare(execution_seed(0, "place", 0), 0)
        rule = SkillPlan(rule_skill(ex.task, "place"), 2.6)
        runs = {}
        for name, plan in (("rule", rule), ("displaced", displace_goal(rule))):
            result = ex.execute(scene, {"place": plan})
            ex.save_strip(result, 0, d / f"{name}.png", "place")  # right after its execution
            (outcome,) = result.outcomes
            runs[name] = {"outcome": dataclasses.asdict(outcome),
                          "physics_steps": int(result.physics_steps)}
        (d / "runs.json").write_text(json.dumps(runs))

    d = shared_data.get("place-physx-s0-e0", build)
    runs = json.loads((d / "runs.json").read_text())
    return {name: (SkillOutcome(**{**r["outcome"],
                                   "failed_terms": tuple(r["outcome"]["failed_terms"])}),
                   r["physics_steps"], d / f"{name}.png") for name, r in runs.items()}


# --------------------------------------------------------------------------------------------
# the part cache of fake task files, for the main job's runs on them (test_pipeline and
# test_bench_pipeline)
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def fake_part_cache(shared_data, fake_tasks) -> Callable[[int], Path]:
    """``fake_part_cache(n_per_set) -> directory``: a ``$SKILLPRIOR_CACHE_DIR`` holding the part
    extractions of ``fake_tasks(n_per_set)`` as the main job's parts stage makes them
    (:func:`skillprior.perception.evaluate.evaluate` with its defaults), so that a job on those
    files reads its parts instead of extracting them."""

    def get(n_per_set: int) -> Path:
        def build(d: Path) -> None:
            import warnings

            from skillprior.perception import PerceptionWarning
            from skillprior.perception.evaluate import evaluate

            with pytest.MonkeyPatch.context() as mp, tempfile.TemporaryDirectory() as out, \
                    warnings.catch_warnings():
                warnings.simplefilter("ignore", PerceptionWarning)  # objects without parts
                mp.setenv("SKILLPRIOR_CACHE_DIR", str(d))
                evaluate(fake_tasks(n_per_set=n_per_set), out)

        return shared_data.get(f"parts-cache-fake-n{n_per_set}", build)

    return get

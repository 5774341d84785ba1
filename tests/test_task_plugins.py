"""Tasks as plug-ins: the resolver (``module:Class``, entry points, errors), the Hydra
``task=<module>:<Class>`` config and the random streams keyed by the task's name.

Each test writes its plug-in modules into its own temporary directory, puts that on
``sys.path`` and resolves them as a user would; the registry of resolved plug-ins is emptied
around every test.
"""

from __future__ import annotations

import itertools
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from skillprior.names import name_key
from skillprior.runs.task_configs import register as register_task_configs
from skillprior.sim.tasks import TASK_NAMES, PlaceTask, get_task, registry, resolve_task, task_names
from skillprior.sim.tasks.registry import TaskSpecError, UnknownTaskError, resolve_config_tasks

_COUNTER = itertools.count()

STACK = '''
from skillprior.sim.tasks.place import PlaceTask

class StackTask(PlaceTask):
    """The place task under another name."""
    name = "{name}"

class NotATask:
    name = "nothing"

NOT_A_CLASS = 3
'''


@pytest.fixture(autouse=True)
def _fresh_registry(monkeypatch):
    monkeypatch.setattr(registry, "_RESOLVED", {})
    register_task_configs()  # as the apps do (a reset of Hydra's plug-ins drops it)


def _module(tmp_path: Path, monkeypatch, source: str, **fmt) -> tuple[str, str]:
    """A module written to ``tmp_path`` (on sys.path); returns (module name, task name)."""
    k = next(_COUNTER)
    module, name = f"lab_tasks_{k}", fmt.pop("name", f"stack{k}")
    (tmp_path / f"{module}.py").write_text(textwrap.dedent(source).format(name=name, **fmt))
    monkeypatch.syspath_prepend(str(tmp_path))
    return module, name


def _dist(tmp_path: Path, monkeypatch, dist: str, entries: dict[str, str]) -> None:
    """A real ``<dist>-0.1.dist-info`` with entry points in ``skillprior.tasks`` on sys.path."""
    info = tmp_path / f"{dist}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    lines = "\n".join(f"{k} = {v}" for k, v in entries.items())
    (info / "entry_points.txt").write_text(f"[skillprior.tasks]\n{lines}\n")
    monkeypatch.syspath_prepend(str(tmp_path))


# --------------------------------------------------------------------------------------------
# the resolver
# --------------------------------------------------------------------------------------------


def test_a_module_class_spec_resolves_and_is_then_known_by_name(tmp_path, monkeypatch):
    module, name = _module(tmp_path, monkeypatch, STACK)
    cls = resolve_task(f"{module}:StackTask")
    assert cls.__name__ == "StackTask" and cls.name == name and issubclass(cls, PlaceTask)
    assert cls.__module__ == module
    assert resolve_task(name) is cls  # a task file records only the name
    assert isinstance(get_task(name), cls) and get_task(name, table_z=0.7).table_z == 0.7
    assert name in task_names() and task_names()[:6] == TASK_NAMES
    assert registry.task_spec(name) == f"{module}:StackTask"
    assert registry.task_spec("pour") == "pour"


def test_the_builtin_names_resolve_to_the_six_tasks():
    for name in TASK_NAMES:
        assert resolve_task(name).name == name
    assert resolve_task(" pour ") is resolve_task("pour")


def test_an_entry_point_resolves_by_name(tmp_path, monkeypatch):
    module, name = _module(tmp_path, monkeypatch, STACK)
    _dist(tmp_path, monkeypatch, "lab_tasks", {name: f"{module}:StackTask"})
    assert name in task_names()  # listed before it is imported
    assert module not in sys.modules
    cls = resolve_task(name)
    assert cls.name == name and cls.__module__ == module
    assert registry.task_spec(name) == name  # a fresh process finds it by its name


def test_a_module_that_does_not_import_names_the_module_and_why(tmp_path, monkeypatch):
    module, _ = _module(tmp_path, monkeypatch, "import numpy\nraise RuntimeError('no robot')\n")
    with pytest.raises(TaskSpecError, match=rf"module '{module}' does not import: "
                                            r"RuntimeError: no robot \(.*line 2\)"):
        resolve_task(f"{module}:StackTask")
    with pytest.raises(TaskSpecError, match=r"module 'no_such_lab.tasks' does not import: "
                                            r"ModuleNotFoundError: No module named 'no_such_lab'"):
        resolve_task("no_such_lab.tasks:StackTask")


def test_a_missing_class_is_named_with_the_module_s_tasks(tmp_path, monkeypatch):
    module, _ = _module(tmp_path, monkeypatch, STACK)
    with pytest.raises(TaskSpecError, match=rf"module '{module}' has no 'Stack'; its Task "
                                            r"subclasses: PlaceTask, StackTask"):
        resolve_task(f"{module}:Stack")


def test_a_class_that_is_not_a_task_is_refused(tmp_path, monkeypatch):
    module, _ = _module(tmp_path, monkeypatch, STACK)
    with pytest.raises(TaskSpecError, match=rf"{module}.NotATask is not a subclass of "
                                            r"skillprior.sim.tasks.Task"):
        resolve_task(f"{module}:NotATask")
    with pytest.raises(TaskSpecError, match=r"3 is not a class"):
        resolve_task(f"{module}:NOT_A_CLASS")
    with pytest.raises(TaskSpecError, match=r"expected '<module>:<Class>'"):
        resolve_task(f"{module}:")


def test_a_plugin_may_not_take_a_builtin_name(tmp_path, monkeypatch):
    module, _ = _module(tmp_path, monkeypatch, STACK, name="pour")
    with pytest.raises(TaskSpecError, match=r"the task name 'pour' .* is already taken by "
                                            r"skillprior.sim.tasks.pour:PourTask"):
        resolve_task(f"{module}:StackTask")


def test_two_entry_points_with_one_name_are_an_error(tmp_path, monkeypatch):
    module, name = _module(tmp_path, monkeypatch, STACK)
    for dist, cls in (("lab_a", "StackTask"), ("lab_b", "Other")):
        (tmp_path / dist).mkdir()
        _dist(tmp_path / dist, monkeypatch, dist, {name: f"{module}:{cls}"})
    with pytest.raises(TaskSpecError, match=rf"task '{name}': 2 'skillprior.tasks' entry "
                                            rf"points have this name: {module}:Other \(lab_b\), "
                                            rf"{module}:StackTask \(lab_a\); uninstall one"):
        resolve_task(name)


def test_an_entry_point_must_be_named_as_its_task(tmp_path, monkeypatch):
    module, name = _module(tmp_path, monkeypatch, STACK)
    _dist(tmp_path, monkeypatch, "lab_tasks", {"stacking": f"{module}:StackTask"})
    with pytest.raises(TaskSpecError, match=rf"entry point 'stacking' .* whose name is "
                                            rf"'{name}'"):
        resolve_task("stacking")


def test_a_name_that_is_nothing_lists_what_is_known():
    with pytest.raises(UnknownTaskError, match=r"^unknown task 'stacks'; known: place, push, "
                                               r"tilt, cut, pour, wipe \(or '<module>:<Class>'"):
        resolve_task("stacks")
    with pytest.raises(KeyError):  # what the callers that looked names up caught
        get_task("stacks")
    with pytest.raises(TaskSpecError, match="expected a task name"):
        resolve_task("")


def test_a_config_s_tasks_resolve_by_their_specs(tmp_path, monkeypatch):
    module, name = _module(tmp_path, monkeypatch, STACK)
    cfg = {"tasks": ["pour", name], "pour": {"file": "p.h5"},
           name: {"file": f"{name}.h5", "spec": f"{module}:StackTask"}}
    got = resolve_config_tasks(cfg)
    assert list(got) == ["pour", name] and got[name].__module__ == module
    with pytest.raises(TaskSpecError, match=rf"task.tasks lists 'other', but task.other.spec "
                                            rf"'{module}:StackTask' is the task '{name}'"):
        resolve_config_tasks({"tasks": ["other"], "other": {"spec": f"{module}:StackTask"}})


# --------------------------------------------------------------------------------------------
# Hydra: task=<module>:<Class>
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("app", ["train", "generate", "experiment", "pipeline"])
def test_hydra_composes_a_plugin_task(app, tmp_path, monkeypatch):
    module, name = _module(tmp_path, monkeypatch, STACK)
    with initialize_config_module("skillprior.conf", version_base="1.3"):
        cfg = compose(app, overrides=[f"task={module}:StackTask", "data_dir=/data"])
        builtin = compose(app, overrides=["task=pour", "data_dir=/data"])
        listed = compose(app, overrides=[f"task=[pour,{module}:StackTask]",
                                         f"task.tasks=[pour,{name}]", "data_dir=/data"])
    task = OmegaConf.to_container(cfg.task, resolve=True)
    assert task == {name: {"skills": ["place"], "file": f"/data/{name}.h5",
                           "spec": f"{module}:StackTask"}, "tasks": [name]}
    assert OmegaConf.to_container(builtin.task, resolve=True) == {
        "pour": {"skills": ["pour"], "file": "/data/pour.h5"}, "tasks": ["pour"]}
    assert list(listed.task.tasks) == ["pour", name] and listed.task[name].file == \
        f"/data/{name}.h5"
    assert list(resolve_config_tasks(cfg.task)) == [name]


def test_a_plugin_task_s_train_folder_is_named_without_a_colon(tmp_path, monkeypatch):
    from hydra.core.hydra_config import HydraConfig

    import skillprior.apps.train  # noqa: F401  (registers the folder-name resolver)

    module, _ = _module(tmp_path, monkeypatch, STACK)
    with initialize_config_module("skillprior.conf", version_base="1.3"):
        cfg = compose("train", overrides=[f"task={module}:StackTask", "prior=uniform"],
                      return_hydra_config=True)
        by_file = compose("train", overrides=["data=/d/push_box.h5", "prior=uniform"],
                          return_hydra_config=True)
    folders = []
    for c in (cfg, by_file):
        HydraConfig.instance().set_config(c)
        try:
            folders.append(Path(OmegaConf.to_container(c.hydra.run, resolve=True)["dir"]))
        finally:
            HydraConfig.instance().cfg = None
    assert folders[0].parts[-3] == f"{module}_StackTask-uniform"
    assert folders[1].parts[-3] == "push_box-uniform"


def test_the_main_job_defaults_to_the_six_and_passes_its_task_on(tmp_path, monkeypatch):
    from hydra.core.hydra_config import HydraConfig

    from skillprior.experiments.pipeline import _task_overrides

    module, name = _module(tmp_path, monkeypatch, STACK)
    with initialize_config_module("skillprior.conf", version_base="1.3"):
        default = compose("pipeline")
        cfg = compose("pipeline", overrides=[f"task={module}:StackTask", "seed=2",
                                             f"task.{name}.skills=[place]"],
                      return_hydra_config=True)
    assert list(default.task.tasks) == list(TASK_NAMES)
    assert list(cfg.task.tasks) == [name]
    assert _task_overrides() == []  # outside a Hydra job
    HydraConfig.instance().set_config(cfg)
    try:
        assert _task_overrides() == [f"task={module}:StackTask", f"task.{name}.skills=[place]"]
    finally:
        HydraConfig.instance().cfg = None


def test_a_plugin_s_bands_score_its_refinement(tmp_path, monkeypatch):
    from skillprior.experiments.refinement import band_margins, skill_bands

    module, _ = _module(tmp_path, monkeypatch, """
from skillprior.sim.tasks.outcomes import Band
from skillprior.sim.tasks.place import PlaceTask
from skillprior.sim.tasks.rules import Goal, SkillRule, pos

class Lift(PlaceTask):
    name = "{name}"
    skills = ("lift",)
    rules = {{"lift": SkillRule(z=Goal(pos("o1", "whole", "z") + 0.1))}}
    bands = {{"lift": (Band("height", 0.08, 0.12),)}}
""")
    with pytest.raises(ValueError, match="no success bands for skill 'lift'"):
        skill_bands("lift")
    resolve_task(f"{module}:Lift")
    assert [b.term for b in skill_bands("lift")] == ["height"]
    assert band_margins("lift", {"height": 0.10})["height"] == pytest.approx(1.0)
    assert band_margins("lift", {"height": 0.13})["height"] == pytest.approx(-0.5)


def test_hydra_reports_a_bad_spec_with_the_resolver_s_error(tmp_path, monkeypatch):
    from hydra.errors import HydraException

    module, _ = _module(tmp_path, monkeypatch, STACK)
    with initialize_config_module("skillprior.conf", version_base="1.3"):
        with pytest.raises(HydraException, match=rf"module '{module}' has no 'Nope'"):
            compose("train", overrides=[f"task={module}:Nope"])
        with pytest.raises(HydraException, match=r"No module named 'no_such_lab'"):
            compose("generate", overrides=["task=no_such_lab.tasks:StackTask"])


def test_hydra_finds_an_entry_point_task_by_name(tmp_path, monkeypatch):
    module, name = _module(tmp_path, monkeypatch, STACK)
    _dist(tmp_path, monkeypatch, "lab_tasks", {name: f"{module}:StackTask"})
    with initialize_config_module("skillprior.conf", version_base="1.3"):
        cfg = compose("train", overrides=[f"task={name}", "data_dir=/d"])
    assert cfg.task[name].file == f"/d/{name}.h5" and list(cfg.task.tasks) == [name]
    from skillprior.runs.task_configs import SCHEME, TaskConfigSource

    listed = TaskConfigSource("test", f"{SCHEME}://").list("task", None)
    assert name in listed and "place" not in listed  # what --help lists beside conf/task/
    from skillprior.runs.task_configs import SCHEME, TaskConfigSource

    listed = TaskConfigSource("test", f"{SCHEME}://").list("task", None)
    assert name in listed and "place" not in listed  # what --help lists beside conf/task/


# --------------------------------------------------------------------------------------------
# seeds from the name
# --------------------------------------------------------------------------------------------


def test_name_key_is_the_first_four_bytes_of_sha256():
    import hashlib

    for name in ("place", "stack", "Ünïcode"):
        want = int(hashlib.sha256(name.encode("utf-8")).hexdigest()[:8], 16)
        assert name_key(name) == want
    assert len({name_key(n) for n in TASK_NAMES}) == 6
    with pytest.raises(ValueError, match="non-empty string"):
        name_key("")


def test_every_stream_is_keyed_by_the_name_not_a_position():
    from skillprior.experiments.execution import EXECUTION_KEY, execution_seed
    from skillprior.experiments.refinement import search_seed
    from skillprior.sim.teach.generate import demo_seed

    def reference(*key):
        ss = np.random.SeedSequence(entropy=3, spawn_key=key)
        return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))

    assert demo_seed(3, "stack", 1, 2) == reference(name_key("stack"), 1, 2)
    assert demo_seed(3, "stack", 1, 2) == demo_seed(3, "stack", 1, 2) != demo_seed(3, "stacks",
                                                                                   1, 2)
    assert execution_seed(3, "stack", 4) == reference(EXECUTION_KEY, name_key("stack"), 4)
    assert search_seed(3, "stack", 0, 1, 2) != search_seed(3, "place", 0, 1, 2)


def test_the_fake_tasks_are_keyed_by_name():
    from skillprior.sim.fake import fake_task

    a, b = fake_task("pour", seed=1, n_per_set=1), fake_task("pour", seed=1, n_per_set=1)
    c = fake_task("cut", seed=1, n_per_set=1)
    np.testing.assert_array_equal(a.demos[0].hand_pos, b.demos[0].hand_pos)
    assert not np.array_equal(a.demos[0].objects["o1"].points, c.demos[0].objects["o1"].points)


def test_a_plugin_task_s_files_repeat_and_differ_from_another_name_s(tmp_path, monkeypatch):
    from skillprior.data import write_task
    from skillprior.sim.teach.demonstrator import DemonstratorConfig
    from skillprior.sim.teach.generate import generate_task

    module, name = _module(tmp_path, monkeypatch, STACK)
    other, other_name = _module(tmp_path, monkeypatch, STACK)
    kw = {"n_per_set": 1, "object_sets": [0], "config": DemonstratorConfig(perceive=False),
          "progress": False}
    first = generate_task(f"{module}:StackTask", 0, **kw)
    again = generate_task(name, 0, **kw)
    renamed = generate_task(f"{other}:StackTask", 0, **kw)
    assert first.task == name and renamed.task == other_name
    assert first.demos[0].seed == again.demos[0].seed != renamed.demos[0].seed
    a = _arrays(write_task(tmp_path / "a" / f"{name}.h5", first))
    b = _arrays(write_task(tmp_path / "b" / f"{name}.h5", again))
    assert sorted(a) == sorted(b) and len(a) > 10
    for key in a:  # every array of the two files, byte for byte
        assert a[key].dtype == b[key].dtype and a[key].tobytes() == b[key].tobytes(), key
    assert not np.array_equal(first.demos[0].hand_pos[0], renamed.demos[0].hand_pos[0])


def _arrays(path) -> dict[str, np.ndarray]:
    import h5py

    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda k, obj: out.__setitem__(k, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
    return {k: np.asarray(v) for k, v in out.items()}


def test_an_app_registers_the_plugin_configs_itself(tmp_path, monkeypatch):
    """Hydra re-discovers its plug-ins whenever its state is restored (a launcher's job, an
    in-process run), which drops a registration made on import: every app redoes it."""
    from app_in_process import run_app
    from hydra.core.plugins import Plugins
    from hydra.core.singleton import Singleton
    from hydra.plugins.search_path_plugin import SearchPathPlugin

    import skillprior.apps.train as train
    from skillprior.runs.task_configs import TaskSearchPath

    module, name = _module(tmp_path, monkeypatch, STACK)
    Singleton.set_state(Singleton.get_state())
    assert TaskSearchPath not in Plugins.instance().discover(SearchPathPlugin)
    run = run_app(train.main, f"task={module}:StackTask", "--cfg", "job")
    assert run.error is None and f"spec: {module}:StackTask" in run.out
    assert f"file: ${{data_dir}}/{name}.h5" in run.out


def _task_in_a_fresh_process(runner, task: str) -> str:
    return type(runner.executor(task).task).__name__


def test_a_scene_worker_in_a_fresh_process_builds_a_plugin_known_here_by_name(tmp_path,
                                                                              monkeypatch):
    """The execution experiment's scene runner, pickled into a spawned worker (as its scene
    pool does), finds a plug-in this process resolved by ``module:Class`` and then knew by
    name only."""
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor

    from skillprior.experiments.execution import ExecutionConfig, SceneRunner

    module, name = _module(tmp_path, monkeypatch, STACK)
    resolve_task(f"{module}:StackTask")
    runner = SceneRunner(ExecutionConfig(), None, {name: ({}, None)}, [], False, tmp_path)
    assert runner.task_specs == {name: f"{module}:StackTask"}
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), *sys.path]))
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        assert pool.submit(_task_in_a_fresh_process, runner, name).result() == "StackTask"

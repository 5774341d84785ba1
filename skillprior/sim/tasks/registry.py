"""Finding a task: the six built-in names, ``module:Class`` specs and ``skillprior.tasks`` entry
points, through one resolver.

A *task spec* is one of

- a built-in name (``"place"``, ``"push"``, ``"tilt"``, ``"cut"``, ``"pour"``, ``"wipe"``),
- ``"<module>:<Class>"``: a :class:`~skillprior.sim.tasks.task.Task` subclass in any importable
  module (``"my_lab.tasks:StackTask"``; ``Class`` may be dotted, ``Outer.Inner``),
- the name of an entry point in the group ``"skillprior.tasks"`` (a distribution's
  ``entry_points.txt``: ``stack = my_lab.tasks:StackTask``), whose name is the task's ``name``,
- the ``name`` of a task already resolved in this process (a task file records only the name).

>>> cls = resolve_task("my_lab.tasks:StackTask")      # type[Task]; checked (Task.check)
>>> task = get_task("stack")                            # now known by its name as well
>>> task_names()                                        # built-ins, resolved, entry points

A plug-in task is checked (:meth:`Task.check`) once, when it is first resolved, so that its
mistakes surface then, each naming the task. Every failure raises :class:`TaskSpecError` (a
ValueError) saying which spec and what is wrong; a spec that names nothing raises
:class:`UnknownTaskError` (also a KeyError).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import traceback
from collections.abc import Iterable, Mapping

from skillprior.sim.tasks.cut import CutTask
from skillprior.sim.tasks.place import PlaceTask
from skillprior.sim.tasks.pour import PourTask
from skillprior.sim.tasks.push import PushTask
from skillprior.sim.tasks.task import Task
from skillprior.sim.tasks.tilt import TiltTask
from skillprior.sim.tasks.wipe import WipeTask

ENTRY_POINT_GROUP = "skillprior.tasks"
"""The entry-point group a distribution lists its tasks in (name → ``module:Class``)."""

BUILTIN_TASKS: dict[str, type[Task]] = {
    t.name: t for t in (PlaceTask, PushTask, TiltTask, CutTask, PourTask, WipeTask)
}
"""The paper's six tasks, by name, in the paper's order."""

_RESOLVED: dict[str, type[Task]] = {}
"""Plug-in tasks resolved in this process, by their ``name``."""


class TaskSpecError(ValueError):
    """A task spec that cannot be resolved (the message says which and why)."""


class UnknownTaskError(TaskSpecError, KeyError):
    """A task spec that names nothing: no built-in, resolved or entry-point task, no ``:``."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


def is_plugin_spec(spec: str) -> bool:
    """Whether ``spec`` has the ``module:Class`` form."""
    return isinstance(spec, str) and ":" in spec


def _entry_points(name: str | None = None) -> list[importlib.metadata.EntryPoint]:
    eps = importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)
    return [ep for ep in eps if name is None or ep.name == name]


def _entry_point_names() -> list[str]:
    return sorted({ep.name for ep in _entry_points()})


def _import_class(spec: str) -> type:
    module_name, _, qualname = spec.partition(":")
    module_name, qualname = module_name.strip(), qualname.strip()
    if not module_name or not qualname:
        raise TaskSpecError(f"task spec {spec!r}: expected '<module>:<Class>' "
                            "(e.g. 'my_lab.tasks:StackTask')")
    try:
        module = importlib.import_module(module_name)
    except Exception as err:  # any error while importing the user's module: say which and why
        where = [f for f in traceback.extract_tb(err.__traceback__)
                 if not f.filename.startswith("<")]
        line = f" ({where[-1].filename}, line {where[-1].lineno})" if where else ""
        raise TaskSpecError(f"task spec {spec!r}: module {module_name!r} does not import: "
                            f"{type(err).__name__}: {err}{line}") from err
    obj = module
    for attr in qualname.split("."):
        try:
            obj = getattr(obj, attr)
        except AttributeError:
            public = sorted(n for n, v in vars(module).items()
                            if isinstance(v, type) and issubclass(v, Task) and v is not Task)
            raise TaskSpecError(
                f"task spec {spec!r}: module {module_name!r} has no {qualname!r}"
                + (f"; its Task subclasses: {', '.join(public)}" if public else
                   "; it defines no Task subclass")) from None
    return obj


def _checked_class(obj, spec: str) -> type[Task]:
    if not isinstance(obj, type):
        raise TaskSpecError(f"task spec {spec!r}: {obj!r} is not a class (expected a subclass "
                            "of skillprior.sim.tasks.Task)")
    if not issubclass(obj, Task) or obj is Task:
        raise TaskSpecError(f"task spec {spec!r}: {obj.__module__}.{obj.__qualname__} is not a "
                            "subclass of skillprior.sim.tasks.Task")
    name = getattr(obj, "name", None)
    if not isinstance(name, str) or not name.strip() or name != name.strip() \
            or any(c in name for c in "/\\:,[]{}=\"' "):
        raise TaskSpecError(f"task spec {spec!r}: {obj.__qualname__}.name must be a non-empty "
                            "string without spaces, slashes, quotes, brackets, ':', ',' or '=' "
                            f"(it names the task's file and config), got {name!r}")
    return obj


def _register(cls: type[Task], spec: str) -> type[Task]:
    """``cls`` (a plug-in) checked once and known by its name from then on."""
    name = cls.name
    taken = BUILTIN_TASKS.get(name) or _RESOLVED.get(name)
    if taken is cls:
        return cls
    if taken is not None:
        raise TaskSpecError(f"task spec {spec!r}: the task name {name!r} of "
                            f"{cls.__module__}:{cls.__qualname__} is already taken by "
                            f"{taken.__module__}:{taken.__qualname__}"
                            + (" (a built-in task)" if name in BUILTIN_TASKS else ""))
    try:
        cls().check()
    except TaskSpecError:
        raise
    except Exception as err:  # the user's declarations: say which task and what is wrong
        raise TaskSpecError(f"task {name!r} ({spec}): {err}") from err
    _RESOLVED[name] = cls
    return cls


def _from_entry_point(name: str) -> type[Task] | None:
    eps = _entry_points(name)
    values = sorted({ep.value.replace(" ", "") for ep in eps})
    if not values:
        return None
    if len(values) > 1:
        owners = []
        for ep in eps:
            dist = getattr(ep, "dist", None)
            owners.append(f"{ep.value} ({dist.name if dist is not None else 'unknown'})")
        raise TaskSpecError(f"task {name!r}: {len(values)} '{ENTRY_POINT_GROUP}' entry points "
                            f"have this name: {', '.join(sorted(set(owners)))}; uninstall one "
                            "or use its 'module:Class' spec")
    spec = values[0]
    if not is_plugin_spec(spec):
        raise TaskSpecError(f"entry point {name!r} ({ENTRY_POINT_GROUP}): expected "
                            f"'module:Class', got {spec!r}")
    cls = _checked_class(_import_class(spec), spec)
    if cls.name != name:
        raise TaskSpecError(f"entry point {name!r} ({ENTRY_POINT_GROUP}) points to {spec}, "
                            f"whose name is {cls.name!r}: the entry point's name must be the "
                            "task's name")
    return _register(cls, spec)


def resolve_task(spec: str | type[Task]) -> type[Task]:
    """The :class:`Task` subclass that ``spec`` names (see the module docstring), checked.

    Raises :class:`TaskSpecError` naming the spec and what is wrong (a module that does not
    import and why, a missing class, a class that is not a Task subclass, two entry points with
    one name, a task whose declarations are inconsistent) and :class:`UnknownTaskError` for a
    name that is nothing.
    """
    if isinstance(spec, type):
        cls = _checked_class(spec, f"{spec.__module__}:{spec.__qualname__}")
        if BUILTIN_TASKS.get(cls.name) is cls:
            return cls
        return _register(cls, f"{cls.__module__}:{cls.__qualname__}")
    if not isinstance(spec, str) or not spec.strip():
        raise TaskSpecError(f"task spec: expected a task name or 'module:Class', got {spec!r}")
    spec = spec.strip()
    if is_plugin_spec(spec):
        return _register(_checked_class(_import_class(spec), spec), spec)
    if spec in BUILTIN_TASKS:
        return BUILTIN_TASKS[spec]
    if spec in _RESOLVED:
        return _RESOLVED[spec]
    cls = _from_entry_point(spec)
    if cls is None:
        raise UnknownTaskError(
            f"unknown task {spec!r}; known: {', '.join(task_names())} (or '<module>:<Class>' "
            f"of a Task subclass, or a '{ENTRY_POINT_GROUP}' entry point)")
    return cls


def get_task(spec: str | type[Task], **kwargs) -> Task:
    """An instance of the task ``spec`` names (:func:`resolve_task`), made with ``kwargs``."""
    return resolve_task(spec)(**kwargs)


def task_name(spec: str | type[Task]) -> str:
    """The ``name`` of the task ``spec`` names (what its file and config are called)."""
    return resolve_task(spec).name


def task_spec(spec: str | type[Task]) -> str:
    """A spec that resolves to the same task in a fresh process (a worker): the name of a
    built-in or entry-point task, ``module:Class`` of any other."""
    cls = resolve_task(spec)
    if BUILTIN_TASKS.get(cls.name) is cls:
        return cls.name
    values = {ep.value.replace(" ", "") for ep in _entry_points(cls.name)}
    here = f"{cls.__module__}:{cls.__qualname__}"
    return cls.name if values == {here} else here


def task_names() -> tuple[str, ...]:
    """The tasks known by name: the built-ins, then those resolved in this process, then the
    entry points' names (not imported)."""
    return tuple(dict.fromkeys([*BUILTIN_TASKS, *_RESOLVED, *_entry_point_names()]))


def resolved_tasks() -> dict[str, type[Task]]:
    """name → class of the built-in tasks and of the plug-ins resolved in this process."""
    return {**BUILTIN_TASKS, **_RESOLVED}


def is_known_name(name: str) -> bool:
    """Whether ``name`` resolves without a ``module:Class`` spec (no module is imported)."""
    return name in BUILTIN_TASKS or name in _RESOLVED or bool(_entry_points(name))


def resolve_all(specs: Iterable[str | type[Task]]) -> list[type[Task]]:
    """:func:`resolve_task` of each spec, in order."""
    return [resolve_task(s) for s in specs]


def resolve_config_tasks(task_cfg: Mapping) -> dict[str, type[Task]]:
    """name → class of every task of a composed ``task`` config (``task.tasks`` and each
    ``task.<name>.spec``, a plug-in's ``module:Class``; absent for the built-ins), so that the
    plug-ins are known by name in this process (a job of a sweep, a worker) from then on."""
    out = {}
    for name in task_cfg.get("tasks") or ():
        entry = task_cfg.get(name) or {}
        spec = entry.get("spec") or name if isinstance(entry, Mapping) else name
        cls = resolve_task(str(spec))
        if cls.name != str(name):
            raise TaskSpecError(f"task.tasks lists {name!r}, but task.{name}.spec {spec!r} is "
                                f"the task {cls.name!r}")
        out[str(name)] = cls
    return out

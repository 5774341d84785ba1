"""Hydra's ``task=<spec>`` for plug-in tasks: a config source that answers ``task/<spec>``.

The built-in tasks have their configs in ``conf/task/<name>.yaml``. For any other spec
(``task=my_lab.tasks:StackTask``, or an entry point's name, ``task=stack``), the
:class:`TaskConfigSource` (scheme ``skillprior-task://``, appended to the search path by
:class:`TaskSearchPath`) synthesizes the same ``@package task`` config from the resolved class:

.. code-block:: yaml

    stack:
      skills: [stack_prep, stack]
      file: ${data_dir}/stack.h5
      spec: my_lab.tasks:StackTask
    tasks: [stack]

Importing this module registers both with Hydra (``Plugins.register``); the apps import it, so
every command that takes a task takes a plug-in (in a sweep's workers too: Hydra's launchers
carry the registered plug-ins). ``:`` and ``.`` pass Hydra's override grammar unquoted.
A spec that does not resolve stops the composition with the resolver's error (which module does
not import and why, which class is missing, ...).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

from hydra.core.config_search_path import ConfigSearchPath
from hydra.core.object_type import ObjectType
from hydra.core.plugins import Plugins
from hydra.plugins.config_source import ConfigLoadError, ConfigResult, ConfigSource
from hydra.plugins.search_path_plugin import SearchPathPlugin
from omegaconf import OmegaConf

from skillprior.sim.tasks.registry import (
    BUILTIN_TASKS,
    TaskSpecError,
    entry_point_names,
    is_known_name,
    is_plugin_spec,
    resolve_task,
)

SCHEME = "skillprior-task"
GROUP = "task"


def task_config(spec: str) -> dict:
    """The ``task`` package of the task ``spec`` names: ``{name: {skills, file, spec},
    tasks: [name]}`` (``file`` interpolates ``${data_dir}``)."""
    cls = resolve_task(spec)
    return {cls.name: {"skills": list(cls.skills), "file": f"${{data_dir}}/{cls.name}.h5",
                       "spec": spec},
            "tasks": [cls.name]}


def _option(config_path: str) -> str | None:
    """The spec of ``task/<spec>[.yaml]``, or None for any other path."""
    path = config_path.strip("/")
    if not path.startswith(GROUP + "/"):
        return None
    option = path[len(GROUP) + 1:]
    return option[:-len(".yaml")] if option.endswith(".yaml") else option


def _answers(spec: str | None) -> bool:
    if not spec or spec in BUILTIN_TASKS:  # conf/task/<name>.yaml answers those
        return False
    return is_plugin_spec(spec) or is_known_name(spec)


class TaskConfigSource(ConfigSource):
    """Answers ``task/<spec>`` for ``module:Class`` specs and entry-point task names."""

    def __init__(self, provider: str, path: str) -> None:
        super().__init__(provider=provider, path=path)

    @staticmethod
    def scheme() -> str:
        return SCHEME

    def load_config(self, config_path: str) -> ConfigResult:
        spec = _option(config_path)
        if not _answers(spec):
            raise ConfigLoadError(f"{SCHEME}: no task config {config_path!r}")
        try:
            node = OmegaConf.create(task_config(spec))
        except TaskSpecError as err:
            raise ConfigLoadError(f"task={spec}: {err}") from err
        return ConfigResult(config=node, path=f"{SCHEME}://", provider=self.provider,
                            header={"package": GROUP})

    def available(self) -> bool:
        return True

    def is_group(self, config_path: str) -> bool:
        return config_path.strip("/") == GROUP

    def is_config(self, config_path: str) -> bool:
        return _answers(_option(config_path))

    def list(self, config_path: str, results_filter: ObjectType | None) -> list[str]:
        """The installed entry points' task names (``--help`` lists them beside the built-ins;
        a ``module:Class`` spec is named, not listed)."""
        if config_path.strip("/") != GROUP or results_filter == ObjectType.GROUP:
            return []
        return [n for n in entry_point_names() if n not in BUILTIN_TASKS]


class TaskSearchPath(SearchPathPlugin):
    """Appends ``skillprior-task://`` to the config search path."""

    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        if not any(e.path == f"{SCHEME}://" for e in search_path.get_path()):
            search_path.append(provider="skillprior-task", path=f"{SCHEME}://")


def register() -> None:
    """Register the source and the search path with Hydra (done once, on import)."""
    plugins = Plugins.instance()
    plugins.register(TaskConfigSource)
    plugins.register(TaskSearchPath)


register()


def command(app: Callable[..., Any]) -> Callable[..., Any]:
    """The installed command around the Hydra app ``app`` (its ``@hydra.main`` function): plug-in
    tasks (``task=<module>:<Class>``) registered with Hydra, then the app, on every call (a
    reset of Hydra's plug-ins, as a sweep's job or an in-process run does, drops the
    registration)."""

    @functools.wraps(app)
    def main(cfg_passthrough=None):
        register()
        return app(cfg_passthrough)

    return main

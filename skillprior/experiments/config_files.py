"""What a composed experiment config (``conf/experiment.yaml``, plain containers) asks to load.

:func:`task_files` (the scored tasks' files), :func:`train_task_files` (the train app's: a
task file ``data=<file>`` or the tasks), :func:`experiment_files` (those plus the pool a
sampled prior learns from), :func:`check_task_skills` (the files hold the skills the config
lists).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from skillprior.data import read_task
from skillprior.learn.priors import prior_specs


def task_files(cfg: Mapping) -> dict[str, str]:
    """task → file of every task in ``cfg["task"]["tasks"]``."""
    task = cfg["task"]
    missing = [t for t in task["tasks"] if t not in task or "file" not in task[t]]
    if missing:
        raise ValueError(f"task.tasks names {missing}, which have no task.<name>.file entry")
    return {t: str(task[t]["file"]) for t in task["tasks"]}


def train_task_files(cfg: Mapping) -> tuple[dict[str, str], dict[str, list[str]]]:
    """task → file and task → skills of what the train app trains: the task file ``cfg["data"]``
    names (any task file, e.g. one imported from recorded demonstrations: its task and skills
    are the file's own, ``task=`` is not used), else every task of ``cfg["task"]["tasks"]``."""
    data = cfg.get("data")
    if data:
        if not Path(data).is_file():
            raise FileNotFoundError(f"data={data}: no such task file")
        task = read_task(data)
        return {task.task: str(data)}, {task.task: list(task.skills)}
    return task_files(cfg), {t: list(cfg["task"][t].get("skills") or [])
                             for t in cfg["task"]["tasks"]}


def check_task_skills(skills, config: Mapping) -> None:
    """The task files' skills must be those the config lists (task.<name>.skills)."""
    for t in config["task"]["tasks"]:
        want = list(config["task"][t].get("skills") or [])
        got = [s for s, d in skills.items() if d.task == t]
        if want and got != want:
            raise ValueError(f"task {t!r}: the file holds skills {got}, the config lists {want}")


def experiment_files(config: Mapping) -> tuple[dict[str, str], list[str]]:
    """The task files an experiment loads, and the tasks whose skills it scores.

    The tasks of ``task.tasks`` (scored) and, where a sampled prior learns from other tasks
    (meta, or uniform without a fixed c; not the curriculum, which pools its own earlier
    skills), those of ``pool_tasks`` (files ``<pool_dir or data_dir>/<task>.h5``: only the
    meta prior's pool and the uniform prior's c, a skill's own task always left out), in
    ``pool_tasks``' order then the rest, so that a skill has the same index (and random
    streams) in a ``task=<one>`` run as with ``task=all``.
    """
    files = task_files(config)
    specs = prior_specs(config.get("priors") or {})
    pooled = config["experiment"]["name"] != "curriculum" and any(
        s.kind == "meta" or (s.kind == "uniform" and s.c is None) for s in specs.values())
    pool_dir = Path(config.get("pool_dir") or config["data_dir"])
    order = [*(t for t in config.get("pool_tasks") or [] if pooled or t in files), *files]
    return ({t: files.get(t, str(pool_dir / f"{t}.h5")) for t in dict.fromkeys(order)},
            list(files))

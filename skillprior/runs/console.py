"""A console a person can read: the warnings of the pipeline's stages collected, not printed.

The libraries warn once per fact (:class:`~skillprior.features.UnmatchedTermWarning` per rule
term that labels nothing, :class:`~skillprior.perception.PerceptionWarning` per object without
parts, ...): right for a library call, dozens of lines for the main job. :class:`WarningLog`
records every warning raised inside :meth:`WarningLog.stage` (the filters in force are kept:
an ignored warning stays ignored, an ``error`` one still raises) and writes the full list, as
it comes, to ``<run_dir>/warnings.log`` and to the file handlers of the root logger (Hydra's
``<job>.log``); :meth:`WarningLog.summary` gives one line per task that warned (count and kind,
and the stages)::

    caught = WarningLog(run_dir, {"pour": ("pour",), "push": ("push_prep", "push")})
    with caught.stage("parts"):
        evaluate(...)
    ...
    for line in caught.summary():
        print(line)
    # warnings, pour: 3 PerceptionWarning (parts); full list in outputs/.../warnings.log

A warning is attributed to the first task whose name, or one of whose skills' names, it
contains as a word (``rules['push_prep'][0]: ...`` → push); one naming none goes under
``(no task named)``. A warning that an earlier stage already raised (the same category and
message: the same rule term, seen again by a second experiment on the same parts) is written to
the log again but counted once.

:func:`shown_path` writes a path as a person reads it (relative to the working directory).

:func:`quiet_console` keeps the INFO lines of a Hydra job (one per task file reused, per task's
part score, per cached part set) out of the console and in the job's log file.
"""

from __future__ import annotations

import logging
import re
import warnings
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

__all__ = ["NO_TASK", "WarningLog", "quiet_console", "shown_path", "task_of"]

NO_TASK = "(no task named)"
LOG_NAME = "warnings.log"

log = logging.getLogger(__name__)


def task_of(message: str, tasks: Mapping[str, Sequence[str]]) -> str:
    """The task a warning's ``message`` names: the first of ``tasks`` (task → its skills) whose
    name or one of whose skills' names occurs in it as a word; :data:`NO_TASK` if none does.
    Skill names are tried first, longest first (``push_prep`` before ``push``)."""
    names = sorted(((s, t) for t, skills in tasks.items() for s in (t, *skills)),
                   key=lambda st: -len(st[0]))
    for name, task in names:
        if re.search(rf"(?<![A-Za-z0-9_]){re.escape(name)}(?![A-Za-z0-9_])", message):
            return task
    return NO_TASK


class WarningLog:
    """Collects the warnings of the stages of one run (see the module docstring).

    ``run_dir``: where ``warnings.log`` goes (created if needed); ``tasks``: task → its skill
    names (for :func:`task_of`)."""

    def __init__(self, run_dir: str | Path, tasks: Mapping[str, Sequence[str]]):
        self.path = Path(run_dir) / LOG_NAME
        self.tasks = {str(t): tuple(s) for t, s in tasks.items()}
        self.seen: set[tuple[str, str]] = set()
        self.counts: dict[str, Counter] = {}  # task → category name → count (each once)
        self.stages: dict[str, list[str]] = {}  # task → the stages that raised its warnings
        self.total = 0  # every record, repeats included (the lines of warnings.log)

    @contextmanager
    def stage(self, name: str) -> Iterator[list]:
        """Record the warnings raised inside and log them all on exit (also on an exception).
        Yields the list of records."""
        with warnings.catch_warnings(record=True) as caught:
            try:
                yield caught
            finally:
                self._record(name, list(caught))

    def _record(self, name: str, caught: list) -> None:
        if not caught:
            return
        lines = [f"[{name}] {w.category.__name__}: {w.message} ({w.filename}:{w.lineno})"
                 for w in caught]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a", encoding="utf-8") as f:
            f.write("".join(line + "\n" for line in lines))
        for line in lines:
            _to_log_files(line)
        self.total += len(caught)
        for w in caught:
            key = (w.category.__name__, str(w.message))
            if key in self.seen:
                continue
            self.seen.add(key)
            task = task_of(str(w.message), self.tasks)
            self.counts.setdefault(task, Counter())[w.category.__name__] += 1
            stages = self.stages.setdefault(task, [])
            if name not in stages:
                stages.append(name)

    def summary(self) -> list[str]:
        """One line per task that warned, in the order of ``tasks`` (then :data:`NO_TASK`):
        the count per kind of warning and the stages; empty if nothing warned."""
        order = [*self.tasks, NO_TASK]
        out = []
        for task in sorted(self.counts, key=order.index):
            kinds = ", ".join(f"{n} {kind}" for kind, n in sorted(self.counts[task].items()))
            out.append(f"warnings, {task}: {kinds} ({'; '.join(self.stages[task])}); "
                       f"full list in {self.path}")
        return out


@contextmanager
def quiet_console(level: int = logging.WARNING) -> Iterator[None]:
    """Raise the root logger's console handlers (stream handlers that are not file handlers)
    to ``level`` inside; the file handlers keep every line."""
    handlers = [h for h in logging.getLogger().handlers
                if isinstance(h, logging.StreamHandler) and not isinstance(h, logging.FileHandler)]
    before = [h.level for h in handlers]
    for h in handlers:
        h.setLevel(max(h.level, level))
    try:
        yield
    finally:
        for h, lv in zip(handlers, before, strict=True):
            h.setLevel(lv)


def _to_log_files(line: str) -> None:
    """``line`` (level WARNING) to the root logger's file handlers only, not to the console."""
    handlers = [h for h in logging.getLogger().handlers if isinstance(h, logging.FileHandler)]
    if not handlers:
        return
    record = log.makeRecord(log.name, logging.WARNING, __file__, 0, line, None, None)
    for h in handlers:
        if record.levelno >= h.level:
            h.handle(record)


def shown_path(path: Path) -> str:
    """``path`` relative to the working directory when inside it (for tables a person reads)."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)

"""docs/tasks.md's complete example runs: its mesh script writes the block, its task module
resolves, and a demonstration of the object set with the user's mesh is generated (the
demonstrator keeps only layouts whose demonstration passes the task's success check)."""

from __future__ import annotations

import re
import runpy
import sys
from pathlib import Path

import pytest

from skillprior.sim.tasks import registry, resolve_task

DOC = Path(__file__).resolve().parents[1] / "docs" / "tasks.md"


@pytest.fixture(autouse=True)
def _fresh_registry(monkeypatch):
    monkeypatch.setattr(registry, "_RESOLVED", {})


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


def test_the_documented_task_runs(tmp_path, monkeypatch):
    from skillprior.sim.teach.demonstrator import DemonstratorConfig
    from skillprior.sim.teach.generate import generate_task

    make_block = next(b for b in _blocks() if "make_block.py" in b)
    task_source = next(b for b in _blocks() if "class StackTask(Task)" in b)
    package = tmp_path / "my_lab"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "make_block.py").write_text(make_block)
    (package / "tasks.py").write_text(task_source)
    runpy.run_path(str(package / "make_block.py"))
    assert (package / "meshes" / "block.stl").is_file()
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        cls = resolve_task("my_lab.tasks:StackTask")
        task = cls()
        assert task.slots == ("o1", "o2") and task.object_sets[1].o2.is_mesh
        assert task.object_sets[1].o2.build().friction == (0.8, 0.7)
        data = generate_task(task, 0, n_per_set=1, object_sets=[1],
                             config=DemonstratorConfig(perceive=False), progress=False)
        assert data.task == "stack" and data.demos[0].objects["o2"].name == "lab_block"
        assert data.demos[0].objects["o2"].part_names == ["top", "body"]
    finally:
        for name in ("my_lab", "my_lab.tasks"):
            sys.modules.pop(name, None)

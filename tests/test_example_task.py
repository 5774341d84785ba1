"""The worked example examples/stack_blocks: a task defined in its own module, outside the
package, with user meshes (PLY + JSON part labels).

Fast: the committed meshes are what the example's script writes, load with their parts, mass
and faces; the task's declarations check; a copy of the task module with a rule over a part
its object lacks is refused with an error naming the part.
Slow: the whole chain with the installed commands (generate → evaluate → train → the execution
experiment → the exported skill.pt2 in a plain-torch process)."""

from __future__ import annotations

import importlib
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from skillprior.sim.world.user_meshes import load_object

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "stack_blocks"
MESHES = EXAMPLE / "stack_blocks" / "meshes"


@pytest.fixture
def example_path(monkeypatch):
    """The example's folder on sys.path (as PYTHONPATH=examples/stack_blocks does)."""
    monkeypatch.syspath_prepend(str(EXAMPLE))
    return EXAMPLE


def test_meshes_are_what_the_script_writes(example_path, tmp_path):
    make_meshes = importlib.import_module("stack_blocks.make_meshes")
    written = make_meshes.write_blocks(tmp_path)
    assert {p.name for p in written} == {p.name for p in MESHES.iterdir()}
    for path in written:
        assert path.read_bytes() == (MESHES / path.name).read_bytes(), path.name


@pytest.mark.parametrize("name", ["cube", "brick", "slab"])
def test_user_mesh_parts_mass_and_frame(example_path, name):
    extents = importlib.import_module("stack_blocks.make_meshes").BLOCKS[name]
    model = load_object(MESHES / f"{name}.ply", MESHES / f"{name}.json", density=600.0)
    assert model.part_names == ("bottom", "top", "sides")
    normals = model.mesh.face_normals
    # every face's label agrees with its outward normal (the JSON is read in file order)
    np.testing.assert_array_less(normals[model.face_part == 0][:, 2], -0.99)
    np.testing.assert_array_less(0.99, normals[model.face_part == 1][:, 2])
    np.testing.assert_allclose(normals[model.face_part == 2][:, 2], 0.0, atol=1e-9)
    lo, hi = model.mesh.bounds
    np.testing.assert_allclose(hi - lo, extents, atol=1e-7)
    np.testing.assert_allclose([lo[2], (lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2], 0.0, atol=1e-7)
    assert model.mass == pytest.approx(600.0 * float(np.prod(extents)), rel=1e-5)


def test_task_declarations_check(example_path):
    task = importlib.import_module("stack_blocks.task").StackTask()
    task.check()
    assert task.skills == ("stack",)
    assert task.task_part_names["o1"] == ("whole", "bottom")
    assert task.catalogue_part_names(0)["o1"] == ("bottom", "top", "sides")
    terms = task.relevance()["stack"]
    assert {(t["object"], t["part"], t["coef"]) for t in terms["z"]} == {
        ("o1", "bottom", -1.0), ("o2", "top", 1.0)}


def _broken_copy(tmp_path: Path, old: str, new: str, package: str):
    """The example's package copied as ``package`` with ``old`` replaced by ``new`` in task.py
    (meshes included), importable from ``tmp_path``."""
    dest = tmp_path / package
    shutil.copytree(EXAMPLE / "stack_blocks", dest)
    source = (dest / "task.py").read_text()
    assert source.count(old) == 1, old
    (dest / "task.py").write_text(source.replace(old, new))
    (dest / "__init__.py").write_text("")
    sys.path.insert(0, str(tmp_path))
    try:
        return importlib.import_module(f"{package}.task")
    finally:
        sys.path.remove(str(tmp_path))


def test_a_rule_over_a_missing_part_is_named(tmp_path):
    module = _broken_copy(tmp_path, 'x=Goal(pos("o2", "top", "x")', 'x=Goal(pos("o2", "lid", "x")',
                          "stack_blocks_lid")
    with pytest.raises(ValueError, match=r"stack/x: o2 has no part 'lid'"):
        module.StackTask().check()


def test_an_affordance_part_the_mesh_lacks_is_named(tmp_path):
    module = _broken_copy(tmp_path, '"o1": {"bottom": ("bottom",)}',
                          '"o1": {"bottom": ("base",)}', "stack_blocks_base")
    with pytest.raises(ValueError, match=r"object set 0 slot o1 has no catalogue part\(s\) "
                                         r"\['base'\]"):
        module.StackTask().check()

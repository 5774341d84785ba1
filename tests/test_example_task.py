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
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from skillprior.sim.tasks.registry import TaskSpecError, resolve_task
from skillprior.sim.world.user_meshes import load_object
from skillprior.skill import load_skill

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
    cube = task.object_sets[0].o1.build()  # a user mesh, with wood's mass and friction
    assert cube.friction == (0.5, 0.4)
    assert cube.mass == pytest.approx(600.0 * 0.05**3)
    terms = task.relevance()["stack"]
    assert {(t["object"], t["part"], t["coef"]) for t in terms["z"]} == {
        ("o1", "bottom", -1.0), ("o2", "top", 1.0)}


def test_the_entry_point_names_the_task_class(example_path):
    meta = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())
    (name, spec), = meta["project"]["entry-points"]["skillprior.tasks"].items()
    cls = resolve_task(spec)
    assert cls.__name__ == "StackTask" and cls.name == name == "stack_blocks"
    shipped = meta["tool"]["setuptools"]["package-data"]["stack_blocks"]
    assert {p.name for p in MESHES.iterdir()} == {
        p.name for pattern in shipped for p in (EXAMPLE / "stack_blocks").glob(pattern)}


def _broken_copy(tmp_path: Path, package: str, *edits: tuple[str, str]) -> str:
    """The example's package copied as ``package`` (meshes included) with each ``(old, new)``
    of ``edits`` made in its task.py (the task renamed ``package`` too, so that it does not
    take the example's name), importable from ``tmp_path``; returns its ``module:Class``."""
    dest = tmp_path / package
    shutil.copytree(EXAMPLE / "stack_blocks", dest)
    source = (dest / "task.py").read_text()
    for old, new in (*edits, ('name = "stack_blocks"', f'name = "{package}"')):
        assert source.count(old) == 1, old
        source = source.replace(old, new)
    (dest / "task.py").write_text(source)
    (dest / "__init__.py").write_text("")
    return f"{package}.task:StackTask"


def test_a_rule_over_a_missing_part_is_named(tmp_path, monkeypatch):
    spec = _broken_copy(tmp_path, "stack_blocks_lid",
                        ('x=Goal(pos("o2", "top", "x")', 'x=Goal(pos("o2", "lid", "x")'))
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(TaskSpecError, match=r"task 'stack_blocks_lid' \(stack_blocks_lid.task:"
                                            r"StackTask\): .*stack/x: .*o2 has no part 'lid'"):
        resolve_task(spec)


def test_an_affordance_part_the_mesh_lacks_is_named(tmp_path, monkeypatch):
    spec = _broken_copy(tmp_path, "stack_blocks_base",
                        ('"o1": {"bottom": ("bottom",)}', '"o1": {"bottom": ("base",)}'))
    monkeypatch.syspath_prepend(str(tmp_path))
    # the message names the task, the slot, the mesh file, the missing label and the labels
    with pytest.raises(TaskSpecError, match=r"stack_blocks_base: object set 0 slot o1: .*"
                                            r"meshes/cube\.ply .*\['base'\] for the affordance "
                                            r"part 'bottom'; its labels: \['bottom', 'top', "
                                            r"'sides'\]"):
        resolve_task(spec)


# -- the whole chain with the installed commands ------------------------------------------------

BIN = Path(sys.executable).parent
SITE = str(Path(torch.__file__).resolve().parents[1])
SPEC = "stack_blocks.task:StackTask"


def command(name: str, *args: str, cwd: Path, env: dict[str, str]) -> str:
    """Run the installed ``skillprior-<name>`` with ``args``; its stdout (it must succeed)."""
    run = subprocess.run([str(BIN / f"skillprior-{name}"), *args], cwd=cwd, env=env,
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, (f"skillprior-{name} failed:\n{run.stdout[-3000:]}\n"
                                 f"{run.stderr[-6000:]}")
    return run.stdout


def last_json(stdout: str) -> dict:
    return json.loads(stdout.strip().splitlines()[-1])


def plain_torch(script: str, work: Path) -> subprocess.CompletedProcess:
    """``script`` in ``python -I -S`` (cwd ``work``) with only torch's site-packages and
    ``work`` on sys.path: skillprior cannot be imported there (the script's first lines check
    it)."""
    prelude = ("import importlib.util, sys\n"
               f"sys.path[:0] = [{str(work)!r}, {SITE!r}]\n"
               "assert importlib.util.find_spec('skillprior') is None, 'skillprior importable'\n"
               "assert importlib.util.find_spec('stack_blocks') is None, 'example importable'\n")
    (work / "controller.py").write_text(prelude + script)
    return subprocess.run([sys.executable, "-I", "-S", str(work / "controller.py")], cwd=work,
                          capture_output=True, text=True, timeout=300)


def installed_example(tmp_path: Path) -> Path:
    """The example built as a wheel (no network: this venv's setuptools) and unpacked into a
    folder: what ``pip install`` puts in site-packages, entry point included."""
    src = tmp_path / "src"
    shutil.copytree(EXAMPLE, src, ignore=shutil.ignore_patterns("*.egg-info", "build"))
    run = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                          "--no-build-isolation", "-w", str(tmp_path / "wheel"), str(src)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    (wheel,) = (tmp_path / "wheel").glob("*.whl")
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
    return site


@pytest.mark.slow
def test_the_chain_generate_evaluate_train_execute_and_plain_torch(tmp_path):
    """generate (SAPIEN, 6 demos) → evaluate (parts) → train (meta prior from fake pool tasks)
    → the execution experiment (PhysX; ground truth succeeds, sabotaged fails) → skill.pt2 in
    plain torch, against the demos it was learned from. generate and the experiment name the
    task ``module:Class`` (the example's folder on PYTHONPATH); train names the entry point
    of the example's installed wheel (``task=stack_blocks``, without the folder)."""
    base = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    inherited = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    env = {**base, "PYTHONPATH": os.pathsep.join([str(EXAMPLE), *inherited]),
           "SKILLPRIOR_CACHE_DIR": str(tmp_path / "cache")}
    data, pool, runs = tmp_path / "data", tmp_path / "pool", tmp_path / "runs"
    common = [f"data_dir={data}", "progress=false"]

    command("fake", "--out", str(pool), "--n-per-set", "2", cwd=tmp_path, env=env)
    out = command("generate", "--config-dir", str(EXAMPLE / "conf"), f"task={SPEC}",
                  "sim=stack_blocks", *common, f"hydra.run.dir={runs / 'generate'}",
                  cwd=tmp_path, env=env)
    task_file = data / "stack_blocks.h5"
    assert out.strip().splitlines()[-1] == str(task_file)

    scores = last_json(command("evaluate", f"data={task_file}", "cache=false",
                               "perception.frame_pngs=false",
                               f"hydra.run.dir={runs / 'evaluate'}", cwd=tmp_path, env=env))
    per_object = scores["tasks"]["stack_blocks"]["per_object"]
    assert per_object["o1"]["parts"]["bottom"]["found"] == 1.0
    assert per_object["o2"]["parts"]["top"]["found"] == 1.0
    assert scores["mean_part_iou"] > 0.6, scores["mean_part_iou"]

    site = installed_example(tmp_path)
    env_installed = {**env, "PYTHONPATH": os.pathsep.join([str(site), *inherited])}
    trained = last_json(command("train", "task=stack_blocks", "prior=meta", f"pool_dir={pool}",
                                *common, f"hydra.run.dir={runs / 'train'}", cwd=tmp_path,
                                env=env_installed))
    skill_dir = Path(trained["skills"]["stack"]).parent
    assert {"skill.pt", "skill.pt2", "load_skill.py", "skill_features.py"} <= {
        p.name for p in skill_dir.iterdir()}

    result = last_json(command(
        "experiment", "experiment=execution", f"task={SPEC}", f"pool_dir={pool}", *common,
        "experiment.executions=2", "experiment.priors=[meta]", "experiment.png=false",
        f"hydra.run.dir={runs / 'execution'}", cwd=tmp_path, env=env))
    assert result["ground_truth"]["success"]["stack"] == 1.0, result["ground_truth"]
    assert result["sabotaged"]["success"]["stack"] == 0.0, result["sabotaged"]
    assert all("centre_offset" in r for r in result["sabotaged"]["reasons"]["stack"]), result[
        "sabotaged"]["reasons"]
    assert result["meta"]["n_executions"] == 2

    # the exported program, run by a controller that has torch and nothing of skillprior
    from skillprior.data import read_task
    from skillprior.sim.teach.demonstrator import skill_features

    info = json.loads(zipfile.ZipFile(skill_dir / "skill.pt2").read(
        next(n for n in zipfile.ZipFile(skill_dir / "skill.pt2").namelist()
             if n.endswith("skill.json"))))
    sys.path.insert(0, str(EXAMPLE))
    try:
        task = resolve_task(SPEC)()
    finally:
        sys.path.remove(str(EXAMPLE))
    demos = read_task(task_file).demos
    rows, shown = [], []
    for demo in demos:
        feats = skill_features(demo, "stack", task)
        # skill.json's part index is 1-based into the slot's task parts (1: the whole)
        rows.append([feats.value((f["object"], task.task_part_names[f["object"]][
            f["part"]["index"] - 1], f["kind"], f["axis"])) for f in info["features"]])
        s, e = demo.segments["stack"]
        shown.append((demo.hand_pos[e] - demo.hand_pos[s]).tolist())
    (tmp_path / "features.json").write_text(json.dumps(rows))
    run = plain_torch(
        "import json, torch\n"
        "from load_skill import load_skill\n"
        "program, info = load_skill('skill.pt2')\n"
        f"x = torch.tensor(json.load(open({str(tmp_path / 'features.json')!r})), "
        "dtype=torch.float64)\n"
        "n = len(x)\n"
        "goal, t, y = program(x, torch.zeros(n, 3, dtype=torch.float64), "
        "torch.full((n,), info['duration'], dtype=torch.float64))\n"
        "print(json.dumps({'goal': goal.tolist(), 'end': y[:, -1].tolist()}))\n", skill_dir)
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    goal, end = np.array(out["goal"]), np.array(out["end"])
    # the same skill in skillprior's own module: the program is its export
    skill = load_skill(skill_dir / "skill.pt")
    np.testing.assert_allclose(goal, skill(torch.tensor(rows, dtype=torch.float64)).numpy(),
                               atol=1e-9)
    # learned from these demos: its goals are theirs (within the teacher's few mm), and the
    # roll-out comes to rest at its goal
    np.testing.assert_allclose(goal, np.array(shown), atol=0.01)
    np.testing.assert_allclose(end, goal, atol=0.002)

"""A complete skill export (issue 22 item 4): ``skill.pt2`` with everything a controller needs.

skill.json holds the plan's duration, the executor's roll-out grid, the orientation path, one
entry per input feature and the weights' SHA-256; ``load_skill.py`` (checks the digest) and
``skill_features.py`` (numpy: the features from part point clouds) are written beside it. The
controller runs are subprocesses started with ``python -I -S`` whose ``sys.path`` holds only
torch's site-packages and the export's folder: ``skillprior`` cannot be imported there.
"""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation, Slerp

from skillprior.experiments.execution import execution_seed
from skillprior.geometry import transform_points
from skillprior.names import SLOTS
from skillprior.sim.execute.controls import rule_skill
from skillprior.sim.execute.executor import ExecutionConfig, Executor
from skillprior.sim.tasks import get_task
from skillprior.skill.export import (
    FEATURES_FILE,
    LOADER_FILE,
    PROGRAM_INFO,
    RATE_HZ,
    SETTLE,
    SkillProgram,
    export_plan,
    rollout_grid,
)
from skillprior.skill.plan import OrientationPath, SkillPlan, scene_features

F64 = torch.float64
SITE = str(Path(torch.__file__).resolve().parents[1])
REPO = Path(__file__).resolve().parents[1]
DURATION = 2.6  # s, about the place demos' mean


def turning_path() -> OrientationPath:
    """A hand that turns 30° about z and 10° about x over the skill (not the identity)."""
    s = np.linspace(0.0, 1.0, 11)
    rots = Rotation.from_euler("zx", np.stack([np.radians(30) * s, np.radians(10) * s**2], 1))
    return OrientationPath(s, rots)


def place_plan() -> SkillPlan:
    return SkillPlan(rule_skill(get_task("place"), "place"), DURATION, turning_path())


def load_module(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_clean(script: str, work: Path, *args: str) -> subprocess.CompletedProcess:
    """``script`` in ``python -I -S`` (cwd ``work``) with torch's site-packages on sys.path;
    the script starts by checking that skillprior cannot be imported."""
    prelude = ("import importlib.util, sys\n"
               f"sys.path.insert(0, {SITE!r})\n"
               f"assert {str(REPO)!r} not in sys.path and '' not in sys.path, sys.path\n"
               "assert importlib.util.find_spec('skillprior') is None, 'skillprior importable'\n")
    (work / "controller.py").write_text(prelude + script)
    return subprocess.run([sys.executable, "-I", "-S", str(work / "controller.py"), *args],
                          cwd=work, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def place_scene():
    """The executor, a new place scene (seed 0, execution 0) and the skill's context at its
    start: the same scene as tests/test_execution.py's ``place`` fixture."""
    ex = Executor("place", ExecutionConfig(clouds="mesh", png=False, physics=False))
    scene = ex.prepare(execution_seed(0, "place", 0), 0)
    teacher = ex.teacher(scene.objects)
    ctx = ex._context("place", scene.parts, scene.start, scene.grasp, teacher.geometry)
    return ex, scene, ctx


def controller_parts(ex, scene, ctx) -> dict[str, list[np.ndarray]]:
    """What a controller's perception hands skill_features: per object its parts' points in
    base_link, the whole first (here the task's ground-truth parts at the context's poses)."""
    module = load_module(Path(__file__).parents[1] / "skillprior/skill/part_features.py", "pf")
    out = {}
    for k, slot in enumerate(SLOTS):
        cloud = ex.task.feature_parts(slot, scene.parts[slot])
        world = transform_points(np.asarray(ctx.poses[slot]), cloud.points)
        out[f"o{k + 1}"] = module.labelled_parts(world, cloud.labels, len(cloud.part_names))
    return out


def test_skill_json_describes_the_plan_features_and_files(tmp_path):
    plan = place_plan()
    task = get_task("place")
    path = export_plan(plan, tmp_path / "skill.pt2", part_names=task.task_part_names)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["skill.pt2", LOADER_FILE, FEATURES_FILE])
    for name, allowed in ((LOADER_FILE, {"hashlib", "json", "zipfile", "torch"}),
                          (FEATURES_FILE, {"numpy"})):
        imports = re.findall(r"^(?:import|from) (\w+)", (tmp_path / name).read_text(), re.M)
        assert imports and set(imports) <= allowed, (name, imports)
    info = json.loads(_info(path))
    assert info["duration"] == DURATION
    n, horizon = rollout_grid(DURATION)
    assert (SETTLE, RATE_HZ) == (ExecutionConfig().settle, ExecutionConfig().rate_hz)
    assert info["rollout"] == {**info["rollout"], "num_steps": n, "horizon": horizon,
                               "rate_hz": RATE_HZ, "settle": SETTLE}
    assert n == round(DURATION * 2.0 * 30.0) + 1 and horizon == 2.0
    assert info["files"] == {"loader": LOADER_FILE, "features": FEATURES_FILE}
    feats = info["features"]
    assert [f["name"] for f in feats] == plan.skill.feature_names == info["feature_names"]
    first = feats[plan.skill.feature_names.index("pos_o2_p2_z")]
    assert first == {"name": "pos_o2_p2_z", "object": "o2", "part": {"index": 2, "name": "top"},
                     "kind": "pos", "axis": "z",
                     "frame": "task frame (base_link axes, origin at the hand for pos)",
                     "box": "axis-aligned bounding box of the part's points"}
    assert feats[0]["part"] == {"index": 1, "name": "whole"} and feats[3]["kind"] == "len"
    # the orientation: the path's keys; slerp between them is the plan's path
    o = info["orientation"]
    s = np.linspace(0, 1, 37)
    got = Slerp(o["s"], Rotation.from_quat(o["quat_xyzw"]))(s).as_matrix()
    np.testing.assert_allclose(got, plan.orientation(s), atol=1e-12)
    assert len(info["weights_sha256"]["total"]) == 64


def test_numpy_features_equal_the_executors_on_a_new_scene(tmp_path, place_scene):
    ex, scene, ctx = place_scene
    plan = place_plan()
    export_plan(plan, tmp_path / "skill.pt2")
    shipped = load_module(tmp_path / FEATURES_FILE, "shipped_features")
    imports = re.findall(r"^(?:import|from) (\S+)", (tmp_path / FEATURES_FILE).read_text(), re.M)
    assert imports == ["numpy"]
    info_feats = json.loads(_info(tmp_path / "skill.pt2"))["features"]
    got = shipped.skill_features(info_feats, ctx.hand[:3, 3], controller_parts(ex, scene, ctx))
    task_parts = {s: ex.task.feature_parts(s, scene.parts[s]) for s in SLOTS}
    want, names = scene_features(ctx.hand[:3, 3], task_parts, ctx.poses)
    assert names == plan.skill.feature_names
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.ptp(want) > 0.05  # real numbers, not all zero


def _info(path: Path) -> str:
    extra = {PROGRAM_INFO: ""}
    torch.export.load(path, extra_files=extra)
    return extra[PROGRAM_INFO]


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_program_refuses_a_duration_that_is_not_positive(tmp_path, bad):
    plan = place_plan()
    m = len(plan.skill.feature_names)
    args = (torch.zeros(2, m, dtype=F64), torch.zeros(2, 3, dtype=F64),
            torch.tensor([1.0, bad], dtype=F64))
    eager = SkillProgram(plan.skill, *rollout_grid(DURATION))
    with pytest.raises(RuntimeError, match="duration"):
        eager(*args)
    program = torch.export.load(export_plan(plan, tmp_path / "skill.pt2")).module()
    with pytest.raises(RuntimeError, match="duration"):
        program(*args)
    program(args[0], args[1], torch.tensor([1.0, 2.0], dtype=F64))  # fine durations pass


def test_program_refuses_a_wrong_feature_count(tmp_path):
    plan = place_plan()
    m = len(plan.skill.feature_names)
    program = torch.export.load(export_plan(plan, tmp_path / "skill.pt2")).module()
    y0, dur = torch.zeros(1, 3, dtype=F64), torch.ones(1, dtype=F64)
    for wrong in (m - 1, m + 1):
        with pytest.raises(Exception, match=str(m)):
            program(torch.zeros(1, wrong, dtype=F64), y0, dur)
        with pytest.raises(ValueError, match="features"):
            plan.skill.rollout(torch.zeros(1, wrong, dtype=F64), y0, dur)


def test_loader_refuses_a_flipped_bit_in_a_bias(tmp_path):
    path = export_plan(place_plan(), tmp_path / "skill.pt2")
    loader = load_module(tmp_path / LOADER_FILE, "shipped_loader")
    _, info = loader.load_skill(path)
    assert info["weights_sha256"] == loader.weights_digest(torch.export.load(path))
    # a copy whose stored weights differ in one bit of the bias, the same skill.json
    ep = torch.export.load(path)
    bias = ep.state_dict["skill.bias"]
    bits = bias.view(torch.int64)
    bits.view(-1)[3] ^= 1
    assert (bias != torch.export.load(path).state_dict["skill.bias"]).sum() == 1
    bad = tmp_path / "bad" / "skill.pt2"
    bad.parent.mkdir()
    torch.export.save(ep, bad, extra_files={PROGRAM_INFO: _info(path)})
    with pytest.raises(ValueError, match=r"changed tensors: \['skill.bias'\]"):
        loader.load_skill(bad)
    loader.load_skill(bad, verify=False)  # it is still a program; only the check refuses it


CONTROLLER = r'''
import json
sys.path.insert(0, sys.argv[1])           # the export's folder: load_skill.py, skill_features.py
from load_skill import load_skill
from skill_features import skill_features
import torch

job = json.loads(open(sys.argv[2]).read())
program, info = load_skill(sys.argv[1] + "/skill.pt2")
phi = skill_features(info["features"], job["hand"], job["parts"])
goal, t, y = program(torch.tensor(phi[None]), torch.tensor([job["hand"]], dtype=torch.float64),
                     torch.tensor([info["duration"]], dtype=torch.float64))
torch.save({"phi": torch.tensor(phi), "t": t[0], "y": y[0], "goal": goal[0],
            "loaded": sorted(m for m in sys.modules if m.startswith("skillprior"))}, sys.argv[3])
'''


def test_a_clean_controller_reproduces_the_executors_commanded_path(tmp_path, place_scene):
    """The executor's commanded path (``Executor._learned_path``: the plan rolled out before
    the IK) in a new scene, and a controller's in a process without skillprior: the numpy
    features from the scene's part clouds, the checked program, skill.json's duration and
    orientation. Positions within 1 mm (they agree to ~1e-15 m), rotations to 1e-9."""
    ex, scene, ctx = place_scene
    plan = place_plan()
    want, offset = ex._learned_path(ctx, plan, scene)
    export_plan(plan, tmp_path / "export" / "skill.pt2")
    parts = controller_parts(ex, scene, ctx)
    job = {"hand": ctx.hand[:3, 3].tolist(),
           "parts": {o: [p.tolist() for p in ps] for o, ps in parts.items()}}
    (tmp_path / "job.json").write_text(json.dumps(job))
    proc = run_clean(CONTROLLER, tmp_path, str(tmp_path / "export"), str(tmp_path / "job.json"),
                     str(tmp_path / "out.pt"))
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = torch.load(tmp_path / "out.pt", weights_only=True)
    assert out["loaded"] == []
    y = out["y"].numpy()
    assert y.shape == (len(want), 3)
    error = np.abs(y - want[:, :3, 3]).max()
    print(f"max |controller − executor| position: {error:.3e} m over {len(y)} samples")
    assert error < 1e-3
    assert error < 1e-9  # the same numbers in fact
    np.testing.assert_allclose(out["goal"].numpy(), offset, rtol=0, atol=1e-12)
    assert np.linalg.norm(want[-1, :3, 3] - want[0, :3, 3]) > 0.05  # the hand moves
    # the orientation: skill.json's path at s = t / duration, applied to the start rotation
    o = json.loads(_info(tmp_path / "export" / "skill.pt2"))["orientation"]
    s = np.clip(out["t"].numpy() / plan.duration, 0, 1)
    rel = Slerp(o["s"], Rotation.from_quat(o["quat_xyzw"]))(s).as_matrix()
    np.testing.assert_allclose((rel @ ctx.hand[:3, :3])[1:], want[1:, :3, :3], atol=1e-9)


def readme_example() -> str:
    """The code block of README.md's "A learned skill in a robot controller" section."""
    text = (REPO / "README.md").read_text()
    section = text.split("### A learned skill in a robot controller (plain torch)", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S)[1]


def test_the_readme_controller_example_runs_as_written(tmp_path):
    code = readme_example()
    assert code.count("SKILL_DIR = ") == 1 and "3.0" not in code
    export_plan(place_plan(), tmp_path / "place" / "skill.pt2")
    code = re.sub(r"^SKILL_DIR = .*$", f"SKILL_DIR = {str(tmp_path / 'place')!r}", code,
                  flags=re.M)
    proc = run_clean(code + "\nprint('README example ok')\n", tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "README example ok" in proc.stdout

"""Skills as plain torch programs (issue 13 item 3): ``skill.pt2`` runs where skillprior is not.

The programs are loaded by ``torch.export.load`` in a subprocess started with ``python -I -S``
(no site-packages processing, so neither the editable install's finder nor PYTHONPATH applies)
whose ``sys.path`` holds only torch's site-packages folder and whose working directory is outside
the repository; the subprocess asserts that ``skillprior`` cannot be found, then runs the
programs. Their outputs must equal the :class:`~skillprior.skill.Skill` modules'.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from app_in_process import run_app

from skillprior.dmp import DMPConstants, rollout
from skillprior.names import AXES, KINDS, feature_name
from skillprior.skill import Skill
from skillprior.skill.export import PROGRAM_FORMAT, PROGRAM_INFO, export_skill, rollout_grid

F64 = torch.float64
SITE = str(Path(torch.__file__).resolve().parents[1])  # where torch (and only the deps) come from
REPO = str(Path(__file__).resolve().parents[1])
DURATION = 1.2  # s
NAMES = [feature_name(kind, k, 1, a) for k in (1, 2) for kind in KINDS for a in AXES]

CONTROLLER = r'''
import importlib.util, json, sys
sys.path.append(sys.argv[1])              # torch's site-packages; -S: the stdlib and nothing else
assert sys.argv[4] not in sys.path and "" not in sys.path, sys.path  # not the repository root
assert importlib.util.find_spec("skillprior") is None, "skillprior is importable"
import torch

runs = []
for program, cases in torch.load(sys.argv[2], weights_only=True):
    extra = {"skill.json": ""}
    controller = torch.export.load(program, extra_files=extra).module()
    runs.append({"info": json.loads(extra["skill.json"]),
                 "outputs": [tuple(controller(*case)) for case in cases]})
torch.save({"runs": runs, "skillprior_loaded": "skillprior" in sys.modules}, sys.argv[3])
'''


def run_without_skillprior(programs: list[tuple[Path, list[tuple]]], work: Path) -> list[dict]:
    """Run each (program, cases) in one clean interpreter; per program its info and outputs."""
    work.mkdir(parents=True, exist_ok=True)
    (work / "controller.py").write_text(CONTROLLER)
    torch.save([(str(p), cases) for p, cases in programs], work / "jobs.pt")
    proc = subprocess.run(
        [sys.executable, "-I", "-S", str(work / "controller.py"), SITE, str(work / "jobs.pt"),
         str(work / "out.pt"), REPO],
        cwd=work, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = torch.load(work / "out.pt", weights_only=True)
    assert out["skillprior_loaded"] is False and len(out["runs"]) == len(programs)
    return out["runs"]


def make_skill(seed: int, m: int = 7) -> Skill:
    g = torch.Generator().manual_seed(seed)
    k1 = DMPConstants().n_basis + 1
    selected = torch.rand(3, m, generator=g) < 0.5
    selected[:, 0] = True
    return Skill(NAMES[:m], ["x", "y", "z"],
                 torch.randn(m, 3, k1, generator=g, dtype=F64),
                 torch.randn(3, k1, generator=g, dtype=F64), selected, num_steps=25,
                 metadata={"skill": f"s{seed}"})


def cases_for(m: int, seed: int = 0) -> list[tuple]:
    g = torch.Generator().manual_seed(100 + seed)
    return [(torch.randn(b, m, generator=g, dtype=F64), torch.randn(b, 3, generator=g, dtype=F64),
             0.5 + torch.rand(b, generator=g, dtype=F64)) for b in (1, 4)]


def expected(skill: Skill, case: tuple, grid: tuple[int, float] | None = None) -> tuple:
    """The goal offset and the roll-out the executor runs (on ``grid``, default the one for a
    plan of DURATION)."""
    features, y0, duration = case
    n, horizon = grid or rollout_grid(DURATION)
    t, y, _ = rollout(skill.shape_parameters(features), y0, duration, n, skill.constants,
                      horizon=horizon)
    return skill(features), t, y


def test_exported_skill_runs_without_skillprior_and_matches_the_module(tmp_path):
    skill, other = make_skill(1), make_skill(2)
    path = export_skill(skill, tmp_path / "out" / "skill.pt2", DURATION)
    assert path.is_file() and not list(path.parent.glob(".*.tmp"))
    cases = cases_for(7)
    (out,) = run_without_skillprior([(path, cases)], tmp_path / "clean")
    info = out["info"]
    assert info["format"] == PROGRAM_FORMAT and info["feature_names"] == skill.feature_names
    n = rollout_grid(DURATION)[0]
    assert info["components"] == ["x", "y", "z"] and info["rollout"]["num_steps"] == n
    assert info["metadata"] == {"skill": "s1"} and info["dtype"] == "float64"
    for case, got in zip(cases, out["outputs"], strict=True):
        want = expected(skill, case)
        b = case[0].shape[0]
        assert [tuple(g.shape) for g in got] == [(b, 3), (b, n), (b, n, 3)]
        for g, w in zip(got, want, strict=True):
            torch.testing.assert_close(g, w, rtol=0, atol=1e-12)
        # the comparison can fail: another skill's outputs differ from this program's
        assert not torch.allclose(got[0], expected(other, case)[0])


def test_trained_skills_are_written_as_programs(tmp_path, fake_tasks):
    """The training app (``skillprior.apps.train``, run in this process) writes skill.pt2 beside
    every skill.pt; each runs without skillprior and gives the saved skill's outputs."""
    import skillprior
    import skillprior.apps.train
    from skillprior.data import read_task
    from skillprior.data.affordance import gt_part_names

    run, data_dir = tmp_path / "train", fake_tasks(n_per_set=5, seed=0)
    parts = gt_part_names(read_task(data_dir / "cut.h5"))  # oracle parts: the file's, named
    run_app(skillprior.apps.train.main, "task=cut", "prior=uniform", "seed=1",
            f"data_dir={data_dir}", "ssvs.num_samples=60",
            "ssvs.warmup=15", "ssvs.num_chains=1", "progress=false", f"hydra.run.dir={run}")
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["per_skill"]["cut"]["program"] == "cut/skill.pt2"
    assert {"cut_prep/skill.pt2", "cut/skill.pt2"} <= set(metrics["artefacts"])
    names = ("cut_prep", "cut")
    skills = [skillprior.load_skill(run / name / "skill.pt") for name in names]
    cases = [cases_for(len(skill.feature_names), seed=len(name))
             for name, skill in zip(names, skills, strict=True)]
    outs = run_without_skillprior([(run / name / "skill.pt2", c)
                                   for name, c in zip(names, cases, strict=True)],
                                  tmp_path / "clean")
    for name, skill, cs, out in zip(names, skills, cases, outs, strict=True):
        assert out["info"]["feature_names"] == skill.feature_names
        assert out["info"]["metadata"]["skill"] == name
        named = {(e["object"], e["part"]["index"]): e["part"]["name"]
                 for e in out["info"]["features"]}
        assert named == {(f"o{k}", i): n for k, ps in enumerate(parts, start=1)
                         for i, n in enumerate(ps, start=1)}
        grid = rollout_grid(out["info"]["duration"])
        assert (out["info"]["rollout"]["num_steps"], out["info"]["rollout"]["horizon"]) == grid
        for case, got in zip(cs, out["outputs"], strict=True):
            for g, w in zip(got, expected(skill, case, grid), strict=True):
                torch.testing.assert_close(g, w, rtol=0, atol=1e-12)


def test_export_is_atomic_and_checks_its_argument(tmp_path, monkeypatch):
    skill = make_skill(3)
    with pytest.raises(ValueError, match="example_batch"):
        export_skill(skill, tmp_path / "a.pt2", DURATION, example_batch=1)
    good = export_skill(skill, tmp_path / "skill.pt2", DURATION)
    before = good.read_bytes()

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(torch.export, "save", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        export_skill(make_skill(4), good, DURATION)
    assert good.read_bytes() == before and not list(tmp_path.glob(".*.tmp"))
    assert PROGRAM_INFO == "skill.json"


def test_a_skill_made_from_views_exports_without_warnings(tmp_path):
    """`Skill.from_selection` passes the selection's weights permuted, and a batch's skill gets
    slices of it: those buffers were views, and torch.export.save warned "No complete tensor
    found in the group! ... may cause issues" on every `python -m skillprior.apps.train`."""
    import warnings

    base = make_skill(4)
    batch_bias = torch.stack([base.bias + 1.0, base.bias])  # (2, D, K+1): skill 1 is a slice
    batch_selected = torch.stack([~base.selected, base.selected])
    skill = Skill(base.feature_names, base.components,
                  base.weights.permute(1, 0, 2).contiguous().permute(1, 0, 2),  # a permuted view
                  batch_bias[1], batch_selected[1], num_steps=25)
    batch_bias.zero_()  # the skill keeps its own copy of its inputs
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        path = export_skill(skill, tmp_path / "skill.pt2", DURATION)
    program = torch.export.load(path).module()
    for case in cases_for(len(skill.feature_names)):
        for got, want in zip(program(*case), expected(base, case), strict=True):
            torch.testing.assert_close(got, want, rtol=0, atol=1e-12)

"""python -m skillprior.apps.execution_seeds: seeds read from their run directories (complete,
partial, missing), mean ± sd per prior and skill, the markdown table, and its README block."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from script_modules import load_script

import skillprior.runs.seeds as seeds_runs
from skillprior.apps.execution_seeds import main
from skillprior.reports.seeds import collect
from skillprior.runs.seeds import read_seed

readme_mod = load_script("readme_results")


def _entry(place: float, cut: float, reasons: dict) -> dict:
    return {"success": {"overall": (place + cut) / 2, "place": place, "cut": cut},
            "reasons": reasons,
            "wall_s_per_execution": {"median": 3.0, "tasks": {"place": 2.0, "cut": 4.0},
                                     "n": 6}}


def _summary(meta: tuple[float, float], gt: tuple[float, float]) -> dict:
    return {"meta": _entry(*meta, {"place": {"check: rests_on_target": 1}, "cut": {}}),
            "ground_truth": _entry(*gt, {"place": {}, "cut": {"collision: arm-table": 2}}),
            "priors": ["meta"], "controls": ["ground_truth"], "physics_steps": 10}


def _complete(root: Path, seed: int, summary: dict, wall: float) -> None:
    d = root / f"seed{seed}"
    d.mkdir(parents=True)
    (d / "metrics.json").write_text(json.dumps({
        "status": "complete", "summary": summary, "wall_s": wall,
        "settings": {"tasks": ["place", "cut"]}}))


@pytest.fixture
def root(tmp_path) -> Path:
    _complete(tmp_path, 0, _summary((1.0, 0.5), (1.0, 1.0)), 300.0)
    _complete(tmp_path, 1, _summary((2 / 3, 0.0), (1.0, 2 / 3)), 320.0)
    d = tmp_path / "seed2"  # stopped after place
    d.mkdir()
    (d / "partial.json").write_text(json.dumps({
        "status": "partial", "tasks_done": ["place"], "wall_s": 50.0,
        "summary": _summary((0.0, 0.0), (0.0, 0.0))}))
    return tmp_path


def test_seeds_are_complete_partial_or_missing(root):
    states = [read_seed(root, s) for s in (0, 1, 2, 3)]
    assert [s["status"] for s in states] == ["complete", "complete", "partial", "missing"]
    assert states[2]["tasks_done"] == ["place"]
    (root / "seed3").mkdir()
    (root / "seed3" / "metrics.json").write_text('{"status": "running"')  # torn: not complete
    assert read_seed(root, 3)["status"] == "missing"


def test_mean_and_sd_over_the_complete_seeds_only(root):
    result = collect(root, [0, 1, 2])
    agg = result["aggregate"]
    assert not result["complete"] and agg["seeds"] == [0, 1] and agg["n_seeds"] == 2
    place = agg["meta"]["place"]
    assert place["mean"] == pytest.approx(np.mean([1.0, 2 / 3]))  # seed 2's zeros left out
    assert place["sd"] == pytest.approx(np.std([1.0, 2 / 3], ddof=1))
    assert agg["ground_truth"]["reasons"]["cut"] == {"collision: arm-table": 4}
    assert agg["meta"]["wall_s_per_execution_median_of_seeds"] == {"place": 2.0, "cut": 4.0}
    stored = json.loads((root / "seeds.json").read_text())
    assert stored["aggregate"]["meta"]["overall"]["n"] == 2
    table = (root / "seeds.md").read_text()
    assert "INCOMPLETE: seed 2 partial (tasks done: place)" in table
    assert "| meta (paper 77.8) | 54.2 ± 29.5 | 83.3 ± 23.6 | 25.0 ± 35.4 |" in table
    assert "collision: arm-table 4" in table


def test_partial_runs_alone_are_shown_as_partial(root):
    result = collect(root, [2])
    assert result["aggregate"]["status"] == "partial" and result["aggregate"]["seeds"] == [2]
    table = (root / "seeds.md").read_text()
    assert table.startswith("Execution success (%) over PARTIAL runs of seeds 2")
    assert "| meta (paper 77.8) | 0.0 |" in table and "until it stopped" in table


def test_complete_seeds_are_not_rerun(root, monkeypatch):
    def refuse(*args, **kw):
        raise AssertionError(f"run_seed called for a complete seed: {args}")

    monkeypatch.setattr(seeds_runs, "run_seed", refuse)
    assert main(["--root", str(root), "--seeds", "0", "1"]) == 0
    assert json.loads((root / "seeds.json").read_text())["complete"] is True


def test_bad_seeds_are_refused(root):
    with pytest.raises(SystemExit):
        main(["--root", str(root), "--seeds", "0", "0"])


def test_readme_gets_the_execution_block(root, tmp_path):
    collect(root, [0, 1])
    readme = tmp_path / "README.md"
    b, e = readme_mod.EXEC_BEGIN, readme_mod.EXEC_END
    readme.write_text(f"intro\n{b}\nold\n{e}\n{readme_mod.BEGIN}\nkept\n{readme_mod.END}\n")
    assert readme_mod.main(["--execution", str(root), "--readme", str(readme)]) == 0
    text = readme.read_text()
    assert "old" not in text and "kept" in text and "| ground_truth |" in text
    assert text.index(b) < text.index("Execution success") < text.index(e)
    assert readme_mod.main(["--execution", str(tmp_path / "none"), "--readme",
                            str(readme)]) == 2

"""scripts/readme_results.py: the main job's table copied into the README's marked block."""

import json
from pathlib import Path

import pytest
from script_modules import load_script

readme_results = load_script("readme_results")


def _run(root: Path, name: str, table: str) -> Path:
    run = root / "2026-12-14" / name
    run.mkdir(parents=True)
    (run / "results.md").write_text(table + "\n")
    (run / ".hydra").mkdir()
    (run / ".hydra" / "overrides.yaml").write_text("- data_dir=/tmp/d\n")
    (run / "metrics.json").write_text(json.dumps({
        "parts": {"mean_part_iou": 0.5, "mode_parts_fraction": 0.996},
        "timings_s": {"parts_s": 200.0, "feature_selection-oracle_s": 60.0, "total_s": 900.0}}))
    return run


def test_the_block_is_replaced_and_the_rest_kept(tmp_path):
    readme = tmp_path / "README.md"
    b, e = readme_results.BEGIN, readme_results.END
    readme.write_text(f"# title\n\nbefore\n{b}\nold table\n{e}\nafter\n")
    run = _run(tmp_path / "pipeline", "10-00-00", "| parts | prior |\n|---|---|")
    assert readme_results.main([str(run), "--readme", str(readme)]) == 0
    text = readme.read_text()
    assert text.startswith("# title\n\nbefore\n" + b) and text.endswith(e + "\nafter\n")
    assert "old table" not in text and "| parts | prior |" in text
    assert "part extraction and scoring 3.3 min" in text and "total 15.0 min" in text
    assert "feature selection, oracle 60 s" in text and "99.6 %" in text
    assert "(`python -m skillprior.apps.pipeline data_dir=/tmp/d`, " in text


def test_the_newest_finished_run_is_the_default(tmp_path):
    root = tmp_path / "pipeline"
    _run(root, "09-00-00", "old")
    newer = _run(root, "10-00-00", "new")
    (root / "2026-12-14" / "11-00-00").mkdir()  # started, not finished
    assert readme_results.latest_run(root) == newer


@pytest.mark.parametrize("text", ["no markers", "<!-- pipeline-results:end --> "
                                  "<!-- pipeline-results:begin -->"])
def test_a_readme_without_one_ordered_block_is_refused(tmp_path, text, capsys):
    readme = tmp_path / "README.md"
    readme.write_text(text)
    run = _run(tmp_path / "pipeline", "10-00-00", "table")
    assert readme_results.main([str(run), "--readme", str(readme)]) == 2
    assert "exactly one" in capsys.readouterr().err and readme.read_text() == text


def test_an_unfinished_run_is_refused(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text(f"{readme_results.BEGIN}\n{readme_results.END}\n")
    run = tmp_path / "run"
    run.mkdir()
    assert readme_results.main([str(run), "--readme", str(readme)]) == 2
    assert "not a finished pipeline run" in capsys.readouterr().err

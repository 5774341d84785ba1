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


def test_the_execution_block_goes_to_the_experiments_page_by_default(tmp_path, monkeypatch):
    (tmp_path / "seeds").mkdir()
    (tmp_path / "seeds" / "seeds.md").write_text("Execution success (%) over seeds 0\n")
    page = tmp_path / "docs" / "experiments.md"
    page.parent.mkdir()
    b, e = readme_results.EXEC_BEGIN, readme_results.EXEC_END
    page.write_text(f"# The experiments\n{b}\nold\n{e}\nafter\n")
    readme = tmp_path / "README.md"
    readme.write_text(f"{readme_results.BEGIN}\nkept\n{readme_results.END}\n")
    monkeypatch.chdir(tmp_path)
    assert readme_results.main(["--execution", "seeds"]) == 0
    text = page.read_text()
    assert "old" not in text and text.endswith(e + "\nafter\n")
    assert text.index(b) < text.index("Execution success") < text.index(e)
    assert readme.read_text() == f"{readme_results.BEGIN}\nkept\n{readme_results.END}\n"


def test_the_repository_files_hold_their_blocks():
    root = Path(__file__).resolve().parents[1]
    readme = (root / readme_results.README).read_text()
    page = (root / readme_results.EXECUTION_PAGE).read_text()
    pipeline = (readme_results.BEGIN, readme_results.END)
    execution = (readme_results.EXEC_BEGIN, readme_results.EXEC_END)
    assert all(readme.count(m) == 1 for m in pipeline)
    assert all(m not in readme for m in execution)
    assert all(page.count(m) == 1 for m in execution)
    assert all(m not in page for m in pipeline)


def test_an_archived_run_regenerates_the_same_block_and_cites_the_archive(tmp_path):
    """``--archive DIR`` keeps the run's artefacts; writing from DIR again changes nothing."""
    readme = tmp_path / "README.md"
    readme.write_text(f"{readme_results.BEGIN}\n{readme_results.END}\n")
    run = _run(tmp_path / "pipeline", "10-00-00", "| parts | prior |\n|---|---|\noracle: 1 "
               "run, from `outputs/pipeline/2026-12-14/10-00-00/feature_selection-oracle`;\n"
               "not archived: from `outputs/pipeline/2026-12-14/10-00-00/train`.")
    agg = run / "feature_selection-oracle" / "aggregate"
    agg.mkdir(parents=True)
    (agg / "fig_precision.png").write_bytes(b"\x89PNG fake")
    (agg / "results.json").write_text("{}")
    (agg / "trials.csv").write_text("not shown")
    archive = tmp_path / "docs" / "runs" / "main_job"
    assert readme_results.main([str(run), "--readme", str(readme), "--archive", str(archive)]) == 0
    first = readme.read_text()
    assert f"From `{archive}`" in first and "run 2026-12-14 10:00:00" in first
    assert "data_dir=/tmp/d" in first  # the run's own overrides, kept in the archive
    assert f"oracle: 1 run, from `{archive}/feature_selection-oracle`;" in first
    assert "from `outputs/pipeline/2026-12-14/10-00-00/train`" in first  # no copy to cite
    assert (archive / "feature_selection-oracle" / "fig_precision.png").read_bytes() == \
        b"\x89PNG fake"
    assert not (archive / "feature_selection-oracle" / "trials.csv").exists()
    (run / "results.md").write_text("changed after archiving\n")  # the archive is its own copy
    assert readme_results.main([str(archive), "--readme", str(readme)]) == 0
    assert readme.read_text() == first


def test_the_committed_archive_is_the_readme_s_block(monkeypatch):
    """README's block is what the committed main-job archive renders (nothing drifted)."""
    root = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(root)
    block = readme_results.render(Path("docs/runs/main_job"))
    assert block in (root / "README.md").read_text()


def test_the_execution_block_cites_the_folder_it_is_read_from(tmp_path):
    """seeds.md names the folder it was collected in; the block names the archive it is from."""
    archive = tmp_path / "docs" / "runs" / "execution_seeds"
    archive.mkdir(parents=True)
    (archive / "seeds.md").write_text(
        "Execution success (%) over seeds 0, 1 (mean ± sd over 2 seeds), from "
        "`outputs/execution_seeds/three`.\n\n| | overall |\n|---|---|\n| meta | 50.0 ± 0.0 |\n")
    block = readme_results.render_execution(archive)
    assert f"seeds), from `{archive}`." in block and "outputs/execution_seeds" not in block
    assert "| meta | 50.0 ± 0.0 |" in block
    assert block.startswith(readme_results.EXEC_BEGIN) and block.endswith(readme_results.EXEC_END)


def test_both_blocks_are_declared_for_docs_blocks():
    declared = {(str(page), name, str(archive))
                for page, name, _, archive in readme_results.DOC_BLOCKS}
    assert declared == {("README.md", "pipeline-results", "docs/runs/main_job"),
                        ("docs/experiments.md", "execution-results", "docs/runs/execution_seeds")}


def test_the_strip_is_copied_to_the_one_place_the_docs_show(tmp_path, monkeypatch, capsys):
    png = tmp_path / "run" / "png" / "pour_e1_meta.png"
    png.parent.mkdir(parents=True)
    png.write_bytes(b"\x89PNG strip")
    monkeypatch.chdir(tmp_path)
    assert readme_results.main(["--strip", str(png)]) == 0
    assert (tmp_path / readme_results.STRIP).read_bytes() == b"\x89PNG strip"
    assert readme_results.main(["--strip", "missing.png"]) == 2
    assert "missing.png is missing" in capsys.readouterr().err
    root = Path(__file__).resolve().parents[1]
    assert (root / readme_results.STRIP).is_file()
    assert f"]({readme_results.STRIP})" in (root / "README.md").read_text()


def test_an_atomic_copy_copies_the_bytes_and_refuses_a_missing_source(tmp_path):
    from skillprior.runs.folders import copy_file_atomic

    src = tmp_path / "a.bin"
    src.write_bytes(bytes(range(256)) * 3)
    out = copy_file_atomic(src, tmp_path / "deep" / "er" / "b.bin")
    assert out.read_bytes() == src.read_bytes()
    assert [p.name for p in out.parent.iterdir()] == ["b.bin"]  # no temporary left
    with pytest.raises(FileNotFoundError, match=r"nothing\.bin is missing"):
        copy_file_atomic(tmp_path / "nothing.bin", tmp_path / "c.bin")
    assert not (tmp_path / "c.bin").exists()

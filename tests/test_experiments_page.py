"""scripts/experiments_page.py: the experiments page's blocks come from the committed archives
under docs/runs/ alone, and regenerating them changes nothing."""

import csv
import json
import shutil
import statistics
from pathlib import Path

import pytest
from script_modules import load_script

page_script = load_script("experiments_page")
ROOT = Path(__file__).resolve().parents[1]
ARCHIVES = tuple(dict.fromkeys(archive for *_, archive in page_script.DOC_BLOCKS))


def _copy_repo(tmp_path: Path) -> Path:
    """The page and its archives alone, in a fresh folder (nothing else to read)."""
    root = tmp_path / "repo"
    for archive in ARCHIVES:
        if (ROOT / archive).is_dir():
            shutil.copytree(ROOT / archive, root / archive)
    (root / "docs").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(ROOT / page_script.PAGE, root / page_script.PAGE)
    return root


def test_the_committed_page_is_what_the_archives_render():
    text = (ROOT / page_script.PAGE).read_text(encoding="utf-8")
    assert page_script.rendered_page(ROOT) == text, (
        "docs/experiments.md's blocks are stale: run scripts/experiments_page.py")


def test_the_blocks_render_from_the_archives_alone(tmp_path):
    root = _copy_repo(tmp_path)
    assert page_script.rendered_page(root) == (ROOT / page_script.PAGE).read_text()
    for page, name, _render, archive in page_script.DOC_BLOCKS:
        assert page == page_script.PAGE and (ROOT / archive).is_dir(), (name, archive)


def test_an_emptied_block_is_written_again(tmp_path):
    root = _copy_repo(tmp_path)
    path = root / page_script.PAGE
    full = path.read_text()
    begin, end = "<!-- diagnose-meta:begin -->", "<!-- diagnose-meta:end -->"
    head, rest = full.split(begin)
    path.write_text(head + begin + "\nstale\n" + end + rest.split(end, 1)[1])
    assert page_script.rendered_page(root) == full


def test_a_page_without_a_block_is_refused(tmp_path):
    root = _copy_repo(tmp_path)
    path = root / page_script.PAGE
    path.write_text(path.read_text().replace("<!-- goal-skills:begin -->", ""))
    with pytest.raises(ValueError, match="goal-skills"):
        page_script.rendered_page(root)


def test_a_missing_archive_is_named(tmp_path):
    root = _copy_repo(tmp_path)
    shutil.rmtree(root / page_script.DIAGNOSE)
    with pytest.raises(FileNotFoundError, match="diagnose_meta"):
        page_script.rendered_page(root)


def test_the_seed_figures_match_the_seeds_own_files():
    """The summary's overall figures against each seed's summary.json, and the ground truth's
    failure count against the rows of the seeds' trials.csv (independent of seeds.json)."""
    text = page_script.render_seeds_summary(ROOT / page_script.SEEDS)
    seeds = json.loads((ROOT / page_script.SEEDS / "seeds.json").read_text())
    for name in ("meta", "uniform", "meta_calibrated", "ground_truth", "sabotaged"):
        per = [json.loads((ROOT / page_script.SEEDS / f"seed{s['seed']}" / "summary.json")
                          .read_text())[name]["success"]["overall"] for s in seeds["seeds"]]
        assert (f"- {name}: {100 * statistics.mean(per):.1f} ± "
                f"{100 * statistics.stdev(per):.1f} %") in text
    failed = n = 0
    for s in seeds["seeds"]:
        with open(ROOT / page_script.SEEDS / f"seed{s['seed']}" / "trials.csv") as f:
            rows = [r for r in csv.DictReader(f) if r["prior"] == "ground_truth"]
        n += len(rows)
        failed += sum(float(r["success"]) != 1.0 for r in rows)
    assert f"it fails {failed} of {n}" in text


def test_the_ratios_match_the_aggregates_results_json():
    """The main job's block from metrics.json against the aggregates' results.json rows."""
    text = page_script.render_main_job(ROOT / page_script.MAIN_JOB)
    for parts in page_script.PARTS:
        rows = json.loads((ROOT / page_script.MAIN_JOB / f"feature_selection-{parts}" /
                           "results.json").read_text())["rows"]
        overall = {(r["prior"], r["metric"]): r["mean"] for r in rows
                   if r["value"] == "overall"}
        ratio = overall[("meta", "recall")] / overall[("uniform", "recall")]
        line = next(x for x in text.splitlines() if x.startswith(f"| {parts} | meta |"))
        assert line.split(" | ")[5] == f"{ratio:.2f}", line


def test_seeds_are_archived_unchanged_and_an_incomplete_root_refused(tmp_path):
    src = tmp_path / "three"
    shutil.copytree(ROOT / page_script.SEEDS, src)
    for s in (0, 1, 2):
        (src / f"seed{s}" / "metrics.json").write_text(json.dumps(
            {"started": f"2026-12-24T17:0{s}:00+00:00",
             "finished": f"2026-12-24T17:1{s}:00+00:00"}))
    dst = page_script.archive_seeds(src, tmp_path / "archive")
    assert (dst / "seeds.md").read_bytes() == (src / "seeds.md").read_bytes()
    trials = Path("seed2") / "trials.csv"
    assert (dst / trials).read_bytes() == (src / trials).read_bytes()
    info = json.loads((dst / "run.json").read_text())
    assert info["date"] == "2026-12-24 17:00:00 – 17:12:00 UTC" and info["cpus"] >= 1
    table = json.loads((src / "seeds.json").read_text())
    (src / "seeds.json").write_text(json.dumps({**table, "complete": False}))
    with pytest.raises(ValueError, match="not every seed is complete"):
        page_script.archive_seeds(src, tmp_path / "again")


def test_the_refinement_counts_agree_with_the_run_s_own_summary():
    """per_skill.json's counts (from the evaluation trials) against summary.json's rates."""
    archive = ROOT / page_script.REFINEMENT
    table = json.loads((archive / "per_skill.json").read_text())["skills"]
    summary = json.loads((archive / "summary.json").read_text())
    for skill, r in table.items():
        for phase in ("before", "after"):
            assert r[phase]["successes"] == round(summary[phase][skill] * r[phase]["executions"])
        assert r["accepted"] == summary["accepted"][skill]
        assert r["search_executions"] == summary["executions_per_skill"][skill]

"""The main job end to end on small fake task files (reused, not regenerated)."""

import json
import subprocess
import sys

from skillprior.experiments.fake import write_fake_tasks
from skillprior.experiments.results import RunRecord, aggregate_records
from skillprior.pipeline import results_table


def _aggregate(recalls, partial=False):
    trials = [{"prior": "meta", "skill": f"s{i}", "precision": 0.5, "recall": r,
               "accuracy": 0.9} for i, r in enumerate(recalls)]
    records = [RunRecord("run", [], "complete", "",
                         {"experiment": "feature_selection", "trials": trials})]
    if partial:
        records.append(RunRecord(None, ["seed=1"], "missing", "never started"))
    return aggregate_records(records)


def test_results_table_puts_ours_beside_the_papers_per_kind_of_parts():
    table = results_table({("feature_selection", "extracted"): (_aggregate([0.2, 0.4]), "a"),
                           ("feature_selection", "oracle"): (_aggregate([1.0, 0.5], True), "b")})
    lines = table.splitlines()
    assert lines[0].startswith("#### Feature selection")
    assert lines[2].startswith("| parts | prior | precision (%), ours | precision, paper |")
    # recall: mean ± std (numpy's, ddof 0) over the trials, beside the paper's 64.9 %
    assert "| extracted | meta | 50.0 ± 0.0 | 48.9 | 30.0 ± 10.0 | 64.9 |" in table
    assert "| oracle | meta | 50.0 ± 0.0 | 48.9 | 75.0 ± 25.0 | 64.9 |" in table
    oracle_note = next(ln for ln in lines if ln.startswith("oracle: "))
    assert "1 of 2 runs" in oracle_note and "PARTIAL" in oracle_note
    assert "PARTIAL" not in next(ln for ln in lines if ln.startswith("extracted: "))


def test_pipeline_cli_on_fake_tasks(tmp_path):
    data = tmp_path / "data"
    write_fake_tasks(data, n_per_set=2)
    stamps = {p.name: p.stat().st_mtime_ns for p in data.glob("*.h5")}
    proc = subprocess.run(
        [sys.executable, "-m", "skillprior.pipeline", f"data_dir={data}", "parts=[oracle]",
         "experiments=[feature_selection]",
         "overrides=['experiment.repetitions=1','ssvs.num_samples=100','ssvs.warmup=20']",
         f"hydra.run.dir={tmp_path}/run"],
        capture_output=True, text=True, timeout=600, check=True)
    last = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(last["results"]) == {"feature_selection/oracle"}
    assert 0 <= last["results"]["feature_selection/oracle"]["meta"]["recall"] <= 1
    results = (tmp_path / "run" / "results.md").read_text()
    assert results.startswith("#### Feature selection") and "| oracle | meta |" in results
    assert (tmp_path / "run" / "feature_selection-oracle" / "metrics.json").is_file()
    charts = tmp_path / "run" / "feature_selection-oracle" / "aggregate"
    assert {"fig_recall.png", "results.csv"} <= {p.name for p in charts.iterdir()}
    assert set(last["timings_s"]) >= {"parts_s", "feature_selection-oracle_s", "total_s"}
    # the task files were reused, not regenerated
    assert {p.name: p.stat().st_mtime_ns for p in data.glob("*.h5")} == stamps

"""The main job end to end on small fake task files (reused, not regenerated) and their part
cache: its Hydra app in this process, and once as ``python -m skillprior.apps.pipeline`` in its
own."""

import json
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from app_in_process import run_app
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from skillprior.experiments.feature_selection import run_feature_selection
from skillprior.learn.task_skills import load_skills
from skillprior.reports.pipeline import results_table, world_lines
from skillprior.reports.results import RunRecord, aggregate_records
from skillprior.runs.folders import clean_json
from skillprior.sim.fake import TASK_NAMES

CONF = Path(__file__).resolve().parents[1] / "conf"


def _aggregate(recalls, partial=False):
    trials = [{"prior": "meta", "skill": f"s{i}", "precision": 0.5, "recall": r,
               "accuracy": 0.9, "accuracy_none": 0.92, "relevant_minus_prior": 0.1 * r,
               "irrelevant_minus_prior": -0.02} for i, r in enumerate(recalls)]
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
    assert lines[2].endswith("| accuracy selecting nothing (%), ours | "
                             "accuracy selecting nothing, paper |")
    # recall: mean ± std (numpy's, ddof 0) over the trials, beside the paper's 64.9 %; the
    # accuracy beside that of selecting nothing (the paper's: 1 − 9.97 % relevant)
    assert ("| extracted | meta | 50.0 ± 0.0 | 48.9 | 30.0 ± 10.0 | 64.9 | 90.0 ± 0.0 | 89.2 | "
            "92.0 ± 0.0 | 90.0 |") in table
    assert "| oracle | meta | 50.0 ± 0.0 | 48.9 | 75.0 ± 25.0 | 64.9 |" in table
    # the power: mean over the trials of posterior − prior (0.1 × recall; −0.02)
    assert ("oracle: mean posterior − prior inclusion probability over the trials: meta "
            "+0.075 relevant, -0.020 irrelevant") in table
    oracle_note = next(ln for ln in lines if ln.startswith("oracle: "))
    assert "1 of 2 runs" in oracle_note and "PARTIAL" in oracle_note
    assert "PARTIAL" not in next(ln for ln in lines if ln.startswith("extracted: "))


def test_world_lines_put_the_structure_beside_the_papers():
    text = world_lines({"oracle": {"world": {"parts_per_scene": 4.25,
                                             "features_per_component": 25.5,
                                             "relevant_fraction": 0.1234}},
                        "extracted": {"meta": {}}})  # no world: no line
    assert text.splitlines()[2] == (
        "- oracle parts: 4.2 parts per scene (paper 4.5), M = 25.5 features per skill "
        "component (paper 27, 25–31), 12.3 % of the (feature, component) pairs relevant "
        "(paper 9.97 %)")
    assert "extracted" not in text and world_lines({"oracle": {}}) == ""


def _job(data: Path, run: Path) -> list[str]:
    """The main job's arguments: oracle parts, feature selection, one short repetition."""
    return [f"data_dir={data}", "parts=[oracle]", "experiments=[feature_selection]",
            "overrides=['experiment.repetitions=1','ssvs.num_samples=100','ssvs.warmup=20']",
            f"hydra.run.dir={run}"]


def test_pipeline_on_fake_tasks(tmp_path, fake_tasks, fake_part_cache, monkeypatch):
    """The main job (its Hydra app, run in this process): the library's numbers, the results
    table, the charts, the timings; the task files reused."""
    import skillprior.apps.pipeline as pipeline

    data = fake_tasks(n_per_set=2)
    monkeypatch.setenv("SKILLPRIOR_CACHE_DIR", str(fake_part_cache(2)))  # the parts are read
    stamps = {p.name: p.stat().st_mtime_ns for p in data.glob("*.h5")}
    last = run_app(pipeline.main, *_job(data, tmp_path / "run")).last_json()
    assert set(last["results"]) == {"feature_selection/oracle"}
    # the numbers are the library's for the same seed and settings
    with warnings.catch_warnings(), initialize_config_dir(config_dir=str(CONF),
                                                          version_base="1.3"):
        warnings.filterwarnings("ignore", message="(?s).*validated against ConfigStore")
        ssvs = OmegaConf.to_container(compose("experiment", overrides=[
            "ssvs.num_samples=100", "ssvs.warmup=20"]).ssvs, resolve=True)
    skills = load_skills({t: data / f"{t}.h5" for t in TASK_NAMES})
    lib = json.loads(json.dumps(clean_json(
        run_feature_selection(skills, repetitions=1, seed=0, ssvs=ssvs)["summary"])))
    got = last["results"]["feature_selection/oracle"]
    for prior in ("meta", "uniform"):
        for k in ("precision", "recall", "accuracy", "accuracy_none"):
            assert got[prior][k] == pytest.approx(lib[prior][k], rel=1e-12), (prior, k)
        assert got[prior]["power"] == pytest.approx(lib[prior]["power"], rel=1e-12)
    assert got["world"]["relevant_fraction"] == pytest.approx(
        lib["world"]["relevant_fraction"])
    results = (tmp_path / "run" / "results.md").read_text()
    assert results.startswith("#### Feature selection") and "| oracle | meta |" in results
    names = skills["place"].feature_names  # pos_o2_p1_x: part o2_p1
    n_parts = len({n.split("_", 1)[1].rsplit("_", 1)[0] for n in names})
    assert (f"- oracle parts: {n_parts:.1f} parts per scene (paper 4.5), "
            f"M = {len(names):.1f} features") in results
    assert (tmp_path / "run" / "feature_selection-oracle" / "metrics.json").is_file()
    charts = tmp_path / "run" / "feature_selection-oracle" / "aggregate"
    assert {"fig_recall.png", "results.csv"} <= {p.name for p in charts.iterdir()}
    assert set(last["timings_s"]) >= {"parts_s", "feature_selection-oracle_s", "total_s"}
    # the task files were reused, not regenerated
    assert {p.name: p.stat().st_mtime_ns for p in data.glob("*.h5")} == stamps


@pytest.mark.slow
def test_pipeline_runs_as_a_program(tmp_path, fake_tasks, fake_part_cache, monkeypatch):
    """``python -m skillprior.apps.pipeline`` in its own process: it exits 0, its last stdout line
    is
    the summary it wrote to metrics.json, and Hydra's job log is in the run directory."""
    run = tmp_path / "run"
    monkeypatch.setenv("SKILLPRIOR_CACHE_DIR", str(fake_part_cache(2)))
    proc = subprocess.run([sys.executable, "-m", "skillprior.apps.pipeline",
                           *_job(fake_tasks(n_per_set=2), run)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    last = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(last["results"]) == {"feature_selection/oracle"}
    assert last == json.loads((run / "metrics.json").read_text())
    assert (run / "pipeline.log").is_file()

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
from skillprior.reports.pipeline import console_table, results_table, world_lines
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


def _execution_aggregate(rates: dict[str, list[float]]):
    """An execution run's aggregate: prior → successes (1/0) of skills a, b in turn."""
    trials = [{"prior": p, "skill": "ab"[i % 2], "success": x}
              for p, xs in rates.items() for i, x in enumerate(xs)]
    return aggregate_records([RunRecord("run", [], "complete", "",
                                        {"experiment": "execution", "trials": trials})])


def test_execution_table_has_the_success_per_skill_and_the_executions():
    agg = _execution_aggregate({"meta": [1, 0, 1, 1, 1, 1], "ground_truth": [1, 1, 1, 1, 1, 1],
                                "sabotaged": [0, 0, 0, 0, 1, 0]})
    table = results_table({("execution", "extracted"): (agg, "x")})
    assert table.startswith("#### Execution (Sec. V-D: 77.8 % on the real PR2)")
    # overall beside the paper's 77.8 % (the meta prior's; none for the controls), ± 1 s.e.:
    # sqrt(p (1 − p) / n) = sqrt(5/36 / 6) = 15.2 %
    assert "| extracted | meta | 83.3 ± 15.2 | 77.8 |" in table
    assert "| extracted | sabotaged | 16.7 ± 15.2 | — |" in table
    # per skill: rate (successes / executions); a: trials 0, 2, 4; b: 1, 3, 5
    assert "| skill | meta | ground_truth | sabotaged |" in table
    assert "| a | 100.0 % (3/3) | 100.0 % (3/3) | 33.3 % (1/3) |" in table
    assert "| b | 66.7 % (2/3) | 100.0 % (3/3) | 0.0 % (0/3) |" in table
    assert "| **overall** | 83.3 % (5/6) | 100.0 % (6/6) | 16.7 % (1/6) |" in table
    # the console keeps the overall table and leaves the per-skill one to results.md
    shown = console_table(table)
    assert "| extracted | meta | 83.3 ± 15.2 | 77.8 |" in shown
    assert "(3/3)" not in shown and "per skill" not in shown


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
    priors = ["meta", "uniform", "meta_calibrated"]  # conf/experiment/feature_selection.yaml's
    lib = json.loads(json.dumps(clean_json(run_feature_selection(
        skills, priors=priors, repetitions=1, seed=0, ssvs=ssvs)["summary"])))
    got = last["results"]["feature_selection/oracle"]
    for prior in priors:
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


@pytest.mark.slow  # 1-3 min on 2 cores: a rendered place task, 2 PhysX scenes in 2 processes
def test_pipeline_runs_the_execution_experiment(tmp_path, fake_tasks, fake_part_cache,
                                                rendered_task, monkeypatch):
    """The main job's execution stage at a tiny scale: a rendered place task (PhysX needs
    rendered objects) beside the fake pool tasks, two executions in two processes; its table
    in results.md beside the paper's 77.8 %, its wall time in timings_s."""
    import shutil

    import skillprior.apps.pipeline as pipeline

    data = tmp_path / "data"
    shutil.copytree(fake_tasks(n_per_set=2), data)
    shutil.copy(rendered_task("place", seed=0, n_per_set=1, object_sets=[0, 1]),
                data / "place.h5")
    cache = tmp_path / "cache"  # a copy: place's extraction is added to it
    shutil.copytree(fake_part_cache(2), cache)
    monkeypatch.setenv("SKILLPRIOR_CACHE_DIR", str(cache))
    stamp = (data / "place.h5").stat().st_mtime_ns
    run = tmp_path / "run"
    last = run_app(pipeline.main, f"data_dir={data}", "parts=[oracle]",
                   "experiments=[execution]", "execution_parts=[oracle]",
                   "sim.n_per_set=1", "sim.object_sets=[0,1]", "sim.demonstrator.perceive=false",
                   "overrides=['ssvs.num_samples=100','ssvs.warmup=20']",
                   "execution_overrides=['task=place','experiment.executions=2',"
                   "'experiment.workers=2','experiment.png=false']",
                   f"hydra.run.dir={run}").last_json()
    assert (data / "place.h5").stat().st_mtime_ns == stamp  # reused, not regenerated
    summary = last["results"]["execution/oracle"]
    assert summary["priors"] == ["meta", "uniform", "meta_calibrated"]
    assert summary["controls"] == ["ground_truth", "sabotaged"]
    assert summary["wall_s"]["workers"] == 2
    assert summary["meta"]["paper_overall"] == pytest.approx(0.778)
    for name in (*summary["priors"], *summary["controls"]):
        assert summary[name]["n_executions"] == 2  # the place skill, twice
    assert last["timings_s"]["execution-oracle_s"] > summary["wall_s"]["total"] > 0
    results = (run / "results.md").read_text()
    assert results.startswith("#### Execution (Sec. V-D: 77.8 % on the real PR2)")
    meta = summary["meta"]["success"]["overall"]
    assert f"| oracle | meta | {100 * meta:.1f} ± " in results
    assert "| skill | meta | uniform | meta_calibrated | ground_truth | sabotaged |" in results
    assert f"| place | {100 * meta:.1f} % ({round(2 * meta)}/2) |" in results
    assert f"| **overall** | {100 * meta:.1f} % ({round(2 * meta)}/2) |" in results
    assert (run / "execution-oracle" / "aggregate" / "fig_execution.png").is_file()

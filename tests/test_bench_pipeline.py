"""scripts/bench_pipeline.py --experiments-only: the main job on an existing data dir, timed
against another source tree, with the check that both give the same numbers."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from script_modules import load_script

from skillprior.experiments.fake import write_fake_tasks

ROOT = Path(__file__).resolve().parents[1]


bench = load_script("bench_pipeline")
SMALL = ["parts=[oracle]", "experiments=[feature_selection]",
         "overrides=['experiment.repetitions=1','ssvs.num_samples=60','ssvs.warmup=10',"
         "'ssvs.num_chains=1']"]


def test_experiment_seconds_sum_the_experiment_runs_only():
    timings = {"demonstrations_s": 3.0, "parts_s": 10.0, "feature_selection-oracle_s": 2.5,
               "goal_prediction-oracle_s": 1.5, "total_s": 20.0}
    assert bench.experiment_seconds(timings) == 4.0


def test_experiments_only_against_the_same_tree_gives_identical_results(tmp_path):
    data = tmp_path / "data"
    write_fake_tasks(data, n_per_set=2)
    out = tmp_path / "bench.json"
    result = bench.main(["--experiments-only", "--data-dir", str(data), "--cache-dir",
                         str(tmp_path / "cache"), "--baseline-src", str(ROOT), "--out",
                         str(out), *SMALL])
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    assert result["identical_results"] is True
    for label in ("baseline", "current"):
        run = result[label]
        assert run["experiments_s"] == run["timings_s"][0]["feature_selection-oracle_s"] > 0
    assert result["ratio_experiments"] > 0 and "feature_selection-oracle_s" in \
        result["ratio_per_stage"]


def test_run_outputs_tell_different_seeds_apart(tmp_path):
    """The comparison behind identical_results can come out False: two seeds differ."""
    data = tmp_path / "data"
    write_fake_tasks(data, n_per_set=2)
    outs = [bench.run_outputs(bench.run_pipeline(tmp_path / f"run{s}", data, [*SMALL,
                                                                                f"seed={s}"],
                                                 tmp_path / "cache"))
            for s in (0, 1)]
    assert outs[0]["runs"].keys() == outs[1]["runs"].keys() == {"feature_selection/oracle"}
    assert outs[0] != outs[1]


def test_experiments_only_refuses_a_data_dir_without_the_task_files(tmp_path):
    with pytest.raises(SystemExit, match=r"lacks the task files of \['place'"):
        bench.main(["--experiments-only", "--data-dir", str(tmp_path),
                    "--out", str(tmp_path / "b.json")])

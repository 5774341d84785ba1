"""scripts/bench_pipeline.py --experiments-only: the main job on an existing data dir, timed
against another source tree, with the check that both give the same numbers.

The script starts each pipeline as ``python -m skillprior.apps.pipeline``; here those commands run
in
this process instead (:func:`pipeline_in_process`, after checking the command, its environment
and its working directory), on the shared fake task files and their part cache.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from app_in_process import run_app
from script_modules import load_script

ROOT = Path(__file__).resolve().parents[1]


bench = load_script("bench_pipeline")
SMALL = ["parts=[oracle]", "experiments=[feature_selection]",
         "overrides=['experiment.repetitions=1','ssvs.num_samples=60','ssvs.warmup=10',"
         "'ssvs.num_chains=1']"]


@pytest.fixture
def pipeline_in_process(monkeypatch, fake_part_cache):
    """The script's ``subprocess.run`` of a pipeline, run in this process; the commands run."""
    import skillprior.apps.pipeline as pipeline

    cache = str(fake_part_cache(2))
    commands = []

    def run(cmd, env, cwd, check):
        assert cmd[:3] == [sys.executable, "-m", "skillprior.apps.pipeline"] and not check
        assert env["SKILLPRIOR_CACHE_DIR"] == cache
        if cwd is not None:  # --baseline-src: its tree first on the path, run from there
            assert Path(cwd) == ROOT  # this tree: its pipeline is the one imported here
            assert env["PYTHONPATH"].split(os.pathsep)[0] == str(cwd)
        commands.append(cmd[3:])
        with monkeypatch.context() as mp:
            mp.setenv("SKILLPRIOR_CACHE_DIR", cache)
            if cwd is not None:
                mp.chdir(cwd)
            error = run_app(pipeline.main, *cmd[3:], check=False).error
        assert error is None, repr(error)
        return subprocess.CompletedProcess(cmd, 0)

    monkeypatch.setattr(bench, "subprocess", SimpleNamespace(run=run))
    return commands


def test_experiment_seconds_sum_the_experiment_runs_only():
    timings = {"demonstrations_s": 3.0, "parts_s": 10.0, "feature_selection-oracle_s": 2.5,
               "goal_prediction-oracle_s": 1.5, "total_s": 20.0}
    assert bench.experiment_seconds(timings) == 4.0


def test_experiments_only_against_the_same_tree_gives_identical_results(
        tmp_path, fake_tasks, fake_part_cache, pipeline_in_process):
    data = fake_tasks(n_per_set=2)
    out = tmp_path / "bench.json"
    result = bench.main(["--experiments-only", "--data-dir", str(data), "--cache-dir",
                         str(fake_part_cache(2)), "--baseline-src", str(ROOT), "--out",
                         str(out), *SMALL])
    assert len(pipeline_in_process) == 2  # the baseline's run and the current tree's
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    assert result["identical_results"] is True
    for label in ("baseline", "current"):
        run = result[label]
        assert run["experiments_s"] == run["timings_s"][0]["feature_selection-oracle_s"] > 0
    assert result["ratio_experiments"] > 0 and "feature_selection-oracle_s" in \
        result["ratio_per_stage"]


def test_run_outputs_tell_different_seeds_apart(tmp_path, fake_tasks, fake_part_cache,
                                                pipeline_in_process):
    """The comparison behind identical_results can come out False: two seeds differ."""
    data = fake_tasks(n_per_set=2)
    outs = [bench.run_outputs(bench.run_pipeline(tmp_path / f"run{s}", data, [*SMALL,
                                                                                f"seed={s}"],
                                                 fake_part_cache(2)))
            for s in (0, 1)]
    assert [c[-1] for c in pipeline_in_process] == ["seed=0", "seed=1"]
    assert outs[0]["runs"].keys() == outs[1]["runs"].keys() == {"feature_selection/oracle"}
    assert outs[0] != outs[1]


def test_experiments_only_refuses_a_data_dir_without_the_task_files(tmp_path):
    with pytest.raises(SystemExit, match=r"lacks the task files of \['place'"):
        bench.main(["--experiments-only", "--data-dir", str(tmp_path),
                    "--out", str(tmp_path / "b.json")])

"""scripts/performance_page.py: the performance page's blocks from the benchmarks' JSON."""

import json
import os
from pathlib import Path

import pytest
from script_modules import load_script

page = load_script("performance_page")
ROOT = Path(__file__).resolve().parents[1]
STAMP = {"machine": "Linux-x86_64", "cpus": 2, "load_average_start": [3.25, 2.0, 1.0],
         "load_average_end": [5.5, 3.0, 2.0]}


def _bench(runs: Path, name: str, result: dict) -> Path:
    folder = runs / f"bench_{name}"
    folder.mkdir(parents=True)
    (folder / f"{name}.json").write_text(json.dumps({**STAMP, **result}))
    (folder / "run.json").write_text(json.dumps({"bench": name, "command": f"python {name}",
                                                 "date": "2026-12-24 18:00 UTC", **STAMP}))
    return folder


def test_archive_keeps_the_json_with_its_date_machine_and_load(tmp_path):
    out = tmp_path / "outputs" / "render.json"
    out.parent.mkdir()
    out.write_text(json.dumps({**STAMP, "first_frame_s": 5.0}))
    os.utime(out, (1798135200, 1798135200))  # 2026-12-24 18:00 UTC
    folder = page.archive("render", out, "python scripts/bench_render.py", root=tmp_path)
    assert folder == tmp_path / "docs" / "runs" / "bench_render"
    assert json.loads((folder / "render.json").read_text())["first_frame_s"] == 5.0
    run = json.loads((folder / "run.json").read_text())
    assert run == {"bench": "render", "command": "python scripts/bench_render.py",
                   "date": "2026-12-24 18:00 UTC", **STAMP}
    (tmp_path / "bare.json").write_text(json.dumps({"first_frame_s": 5.0}))
    with pytest.raises(ValueError, match="has no 'machine'"):
        page.archive("render", tmp_path / "bare.json", "x", root=tmp_path)
    with pytest.raises(ValueError, match="unknown benchmark 'gpu'"):
        page.archive("gpu", out, "x", root=tmp_path)


def test_the_ssvs_block_derives_the_cost_of_a_problem_sweep(tmp_path):
    timing = {"one_problem_1chain_s": 0.007, "batch540_1chain_s": 0.648,
              "batch540_4chain_s": 2.5, "one_problem_1chain_pyro_mcmc_s": 0.07}
    folder = _bench(tmp_path, "ssvs", {
        "sweeps": {"warmup": 200, "num_samples": 1000}, "repeats": 5,
        "timing": {"collapsed": timing,
                   "collapsed_per_problem": {**timing, "batch540_1chain_s": 1.944}},
        "accuracy": {"collapsed": {"mean_max_abs_error": 0.0123}}})
    block = page.render_ssvs(folder)
    # 0.648 s / (540 problems × 1200 sweeps) = 1.0 µs; 1.944 s → 3.0 µs; 0.07 / 0.007 = 10×
    assert "costs 1.0 µs of wall time" in block and "against 3.0 µs" in block
    assert "takes 0.07 s, 10.0× the compiled path" in block
    assert "| 540 problems (M = 27, N = 5, K+1 = 5, 200 + 1000 sweeps), 1 chain | **0.648 s** | " \
           "1.94 s |" in block
    assert "error of an inclusion probability is 0.012" in block
    assert "load average 3.2 at the start and 5.5 at the end" in block


def test_the_power_block_says_what_the_default_finds(tmp_path):
    def cell(rel, irr, recall, fpr):
        return {"relevant_minus_prior": rel, "irrelevant_minus_prior": irr, "recall": recall,
                "false_positive_rate": fpr}

    folder = _bench(tmp_path, "power", {
        "settings": {"problems_per_cell": 30, "prior": 0.1, "seed": 0,
                     "default_scaling": "physical", "ssvs": "defaults"},
        "cells": {"mixed/N5/physical": cell(-0.031, -0.044, 0.01, 0.0),
                  "mixed/N15/physical": cell(0.12, -0.074, 0.18, 0.0),
                  "mixed/N15/centimetre": cell(0.559, -0.068, 0.69, 0.006)}})
    block = page.render_power(folder)
    rows = [ln for ln in block.splitlines() if ln.startswith("| mixed")]
    assert rows == ["| mixed | 5 | **physical** | −0.031 | −0.044 | 0.01 | 0.000 |",
                    "| mixed | 15 | **physical** | +0.120 | −0.074 | 0.18 | 0.000 |",
                    "| mixed | 15 | centimetre | +0.559 | −0.068 | 0.69 | 0.006 |"]
    assert "posteriors move more than the irrelevant ones' at N = 5 (−0.031 against −0.044) " \
           "and more than the irrelevant ones' at N = 15 (+0.120 against −0.074)" in block
    assert "finds 18 % of the planted features at N = 15 (false-positive rate 0.000), short " \
           "of 50 %" in block
    assert "only with `centimetre` (mixed shapes: recall 0.69" in block


def test_the_main_job_block_sums_the_committed_stage_times(monkeypatch):
    monkeypatch.chdir(ROOT)
    block = page.render_main_job(page.MAIN_JOB)
    timings = json.loads((ROOT / page.MAIN_JOB / "metrics.json").read_text())["timings_s"]
    learning = sum(v for k, v in timings.items()
                   if k.startswith(("feature_selection-", "goal_prediction-")))
    assert f"| the 4 feature-selection and goal-prediction runs | {learning:.0f} s |" in block
    assert f"| total | **{timings['total_s']:.0f} s (" in block
    assert "9 skills × 3 executions × 3 priors and 2 controls, PhysX, 2 worker processes" in block


def test_the_tests_block_reads_the_tiers(tmp_path):
    folder = _bench(tmp_path, "tests", {
        "source": "scripts/bench_tests.py", "total_s": 776,
        "tiers": {"fast": {"wall_s": 229, "passed": 1334, "xfailed": 1},
                  "all": {"wall_s": 503.4, "passed": 1356, "failed": 2, "xfailed": 1}}})
    block = page.render_tests(folder)
    assert block.startswith("From scripts/bench_tests.py, 2 CPUs (Linux-x86_64), load average "
                            "3.2 at the start: 12 min 56 s in all.")
    assert "`make test`: no `slow`, no `cluster` test) 3 min 49 s (1334 passed, 1 expected " \
           "failure)" in block
    assert "8 min 23 s (1356 passed, 2 failed, 1 expected failure)" in block


def test_the_overview_says_whether_the_parts_agree_across_workers(tmp_path):
    _bench(tmp_path, "render", {"frames": 10, "first_frame_s": 5.01,
                                "later_frame_s": {"median": 0.0615, "max": 0.0804}})
    ik = {"targets": 1000, "restarts": 8, "position_tol_m": 1e-3}
    _bench(tmp_path, "ik", {"threads": 1, "cases": {
        "positions": {**ik, "reached": 1.0, "wall_s": 0.041, "orientation_tol_rad": None},
        "full_poses": {**ik, "reached": 0.999, "wall_s": 1.2, "orientation_tol_rad": 0.01}}})
    _bench(tmp_path, "physics", {"cases": {
        "arm_moving": {"median_ms_per_physics_step": 0.684, "median_wall_s_per_10s_motion": 3.49},
        "arm_moving_40_spheres": {"median_ms_per_physics_step": 0.70,
                                  "median_wall_s_per_10s_motion": 3.6}},
        "pour": {"runs": [{"wall_s": 5.8, "success": True}, {"wall_s": 7.24, "success": False}],
                 "median_wall_s_per_pour": 6.5}})
    tasks = {"pour": {"mean_part_iou": 0.6}, "cut": {"mean_part_iou": 0.5}}
    _bench(tmp_path, "parts_2workers", {"tasks": tasks, "total_seconds": 32.8, "workers": 2})
    one = _bench(tmp_path, "parts_1worker", {"tasks": tasks, "total_seconds": 84.1,
                                             "workers": 1})
    block = page.render_measured(tmp_path)
    assert "first 5.0 s (shaders), then 62 ms median, 80 ms at most (load 3.2)" in block
    assert "| IK, 1000 position targets, up to 8 restarts | 100.0 % within 1 mm, 0.04 s" in block
    assert "| IK, 1000 full poses, up to 8 restarts | 99.9 % within 1 mm and 0.01 rad, 1.20 s" \
        in block
    assert "0.68 ms, 3.5 s wall per 10 s of motion; with 40 spheres in the cup 0.70 ms" in block
    assert "5.8–7.2 s over 2 pours (1 succeeded), median 6.5 s" in block
    assert "32.8 s with 2 worker processes against 84.1 s in 1 (the same mean part IoU" in block
    assert "Measured on 2 CPUs (Linux-x86_64) — render 2026-12-24 18:00 UTC, load 3.2 → 5.5 " \
           f"(`{tmp_path / 'bench_render'}`); IK 2026-12-24 18:00 UTC" in block
    assert f"; parts, 1 worker 2026-12-24 18:00 UTC, load 3.2 → 5.5 " \
           f"(`{tmp_path / 'bench_parts_1worker'}`). Load: " in block
    floor = page.render_demos_floor(tmp_path / "bench_render")
    # 6 tasks × 15 demos × 12 views + 584 head frames = 1664 pictures; × 61.5 ms = 102 s
    assert "about 1664 pictures" in floor and "at 62 ms each" in floor and "≈ 102 s" in floor
    (one / "parts_1worker.json").write_text(json.dumps(
        {**STAMP, "tasks": {**tasks, "cut": {"mean_part_iou": 0.4}}, "total_seconds": 84.1,
         "workers": 1}))
    assert "(DIFFERENT mean part IoU" in page.render_measured(tmp_path)
    (one / "run.json").unlink()
    with pytest.raises(FileNotFoundError, match="--run parts_1worker"):
        page.render_measured(tmp_path)


def test_every_benchmark_the_page_quotes_has_a_command_and_a_block():
    assert {"ssvs", "render", "ik", "physics", "parts_2workers", "parts_1worker", "power",
            "tests"} <= set(page.BENCHES)
    names = [name for _, name, _, _ in page.DOC_BLOCKS]
    text = (ROOT / page.PAGE).read_text()
    assert len(names) == len(set(names))
    assert all(text.count(f"<!-- {n}:begin -->") == 1 for n in names)

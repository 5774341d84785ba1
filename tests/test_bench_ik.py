"""scripts/bench_ik.py: the share of reachable targets the IK reaches, checked by FK."""

import json

import pytest
import torch
from script_modules import load_script

bench_ik = load_script("bench_ik")


def test_reachable_targets_are_reached_and_the_json_is_written(tmp_path):
    out = tmp_path / "ik.json"
    threads = torch.get_num_threads()
    try:
        result = bench_ik.main(["--targets", "10", "--out", str(out)])
    finally:
        torch.set_num_threads(threads)
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    positions, poses = result["cases"]["positions"], result["cases"]["full_poses"]
    assert positions["targets"] == poses["targets"] == 10
    assert positions["reached"] == 1.0  # FK of in-limit joints: every target is reachable
    assert poses["reached"] >= 0.9 and poses["orientation_tol_rad"] == 0.01
    assert positions["orientation_tol_rad"] is None and positions["wall_s"] > 0


def test_a_target_off_by_more_than_the_tolerance_is_not_counted():
    kin = bench_ik.pr2_arm("right")
    targets, _ = bench_ik.front_targets(kin, 4, seed=3)
    far = targets.clone()
    far[0, 0] += 3.0  # 3 m beyond the arm's reach
    case = bench_ik.one_case(kin, far)
    assert case["reached"] == pytest.approx(0.75)

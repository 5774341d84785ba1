"""Benchmark the batched inverse kinematics: share of targets reached and wall seconds.

    .venv/bin/python scripts/bench_ik.py [--targets 1000] [--seed 0] [--out outputs/bench/ik.json]

Targets are the tool poses (forward kinematics) of random in-limit configurations of the right
arm with the tool in front of the PR2 (x > 0.4 m, 0.3 m < z < 1.6 m), so every one is
reachable. ``solve_ik`` runs once on the positions alone and once on the full poses (position
within 1 mm and orientation within 0.01 rad, 8 random restarts), in one torch thread, after a
warm-up call. The share reached is checked by forward kinematics of the returned joints, not
taken from the solver's report. The JSON (written atomically) holds per case the targets, the
share reached, the wall seconds and the restarts, with the machine and the load average at the
start and the end; the last line printed is that JSON.
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from skillprior.robot.ik import solve_ik
from skillprior.robot.kinematics import pr2_arm
from skillprior.runs.folders import write_json_atomic
from skillprior.runs.machine import load_average, machine_stamp

POSITION_TOL, ORIENTATION_TOL, RESTARTS = 1e-3, 1e-2, 8


def front_targets(kin, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """FK positions (n, 3) and wxyz quaternions (n, 4) of in-limit configurations in front."""
    g = torch.Generator().manual_seed(seed)
    pos, quat = kin.forward(kin.sample(20 * n, g))
    front = (pos[:, 0] > 0.4) & (pos[:, 2] > 0.3) & (pos[:, 2] < 1.6)
    if int(front.sum()) < n:
        raise RuntimeError(f"only {int(front.sum())} of {20 * n} samples lie in front")
    return pos[front][:n], quat[front][:n]


def one_case(kin, targets, quats=None) -> dict:
    """Solve once (timed) and check the joints by forward kinematics."""
    kw = {"position_tol": POSITION_TOL, "restarts": RESTARTS,
          "generator": torch.Generator().manual_seed(0)}
    if quats is not None:
        kw["orientation_tol"] = ORIENTATION_TOL
    start = time.perf_counter()
    res = solve_ik(kin, targets, quats, **kw)
    wall = time.perf_counter() - start
    pos, quat = kin.forward(res.q)
    ok = (pos - targets).norm(dim=-1) < POSITION_TOL
    if quats is not None:  # the angle between two unit quaternions: 2 acos |<q1, q2>|
        angle = 2 * torch.acos((quat * quats).sum(-1).abs().clamp(max=1.0))
        ok &= angle < ORIENTATION_TOL
    return {"targets": len(targets), "reached": float(ok.double().mean()), "wall_s": wall,
            "restarts": RESTARTS, "position_tol_m": POSITION_TOL,
            "orientation_tol_rad": None if quats is None else ORIENTATION_TOL}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="outputs/bench/ik.json")
    args = parser.parse_args(argv)
    if args.targets < 1:
        parser.error("--targets must be at least 1")
    stamp = machine_stamp()
    torch.set_num_threads(1)
    kin = pr2_arm("right")
    targets, quats = front_targets(kin, args.targets, args.seed)
    solve_ik(kin, targets[:8], quats[:8], orientation_tol=ORIENTATION_TOL)  # warm-up
    result = {"arm": "right", "seed": args.seed, "threads": 1, **stamp,
              "cases": {"positions": one_case(kin, targets),
                        "full_poses": one_case(kin, targets, quats)},
              "load_average_end": load_average()}
    write_json_atomic(args.out, result)
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()

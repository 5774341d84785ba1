"""Benchmark the PhysX runner: ms per physics step and wall seconds per 10 s of arm motion.

    .venv/bin/python scripts/bench_physics.py [--out bench_physics.json] [--repeats 3]

Scenes (each repeat builds a fresh one): the right arm moves its hand back and forth (15 cm,
min-jerk, 2 s per stroke) for ``--seconds`` of simulated time, (a) with a held cup and a can on
the table, (b) the same with ``--spheres`` 5 mm spheres in the cup. Rates are the runner's
defaults (500 Hz physics, 100 Hz control). Reported: the median over repeats of ms per physics
step (stepping, contact logging and recording; ``PhysicsRunner.trace.wall_s`` / steps), of the
same for PhysX's own step alone (``trace.step_wall_s``) and of
wall seconds per 10 s of motion, and the machine with its load averages at the start and the
end (:mod:`skillprior.runs.machine`; the machine may be shared). With ``--pour-data`` (a pour
task file), also the ground-truth pour (the rules as skills,
:func:`~skillprior.experiments.execution.control_plans`) executed in PhysX in
``--pour-executions`` new scenes per ``--pour-seeds`` seed: per pour its wall time, physics
steps, grains and grains in the bowl, and the median wall time. The JSON is written atomically.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np
import torch

from skillprior.geometry import quat_wxyz
from skillprior.robot import solve_ik, track_ik
from skillprior.runs.folders import write_json_atomic
from skillprior.runs.machine import load_average, machine_stamp
from skillprior.sim.execute.physx_arm import PhysicsConfig, PhysicsRunner
from skillprior.sim.teach.demonstrator import arm_kinematics
from skillprior.sim.world.objects import make_object
from skillprior.sim.world.scene import DEFAULT_JOINTS, SceneObject, TableScene, place_on_table

TABLE_Z = 0.65


def _stroke(kin, q0, p0, p1, seconds, rate=30.0):
    n = round(seconds * rate) + 1
    s = np.linspace(0, 1, n)
    s = s**3 * (10 - 15 * s + 6 * s**2)
    P = p0 + s[:, None] * (p1 - p0)
    quat = torch.as_tensor(quat_wxyz(np.repeat(np.eye(3)[None], n, 0)))
    res = track_ik(kin, torch.as_tensor(P), quat, q_start=torch.as_tensor(q0),
                   position_tol=1e-3, orientation_tol=1e-2, restarts=0)
    if not res.all_success:
        raise RuntimeError("the benchmark's stroke is out of reach")
    return np.linspace(0, seconds, n), res.q.numpy()


def one_run(kin, spheres: int, seconds: float, config: PhysicsConfig) -> dict:
    cup, can = make_object("cup", handle=False), make_object("large_can")
    scene = TableScene([SceneObject("cup", cup.mesh, np.eye(4), collision=cup.collision,
                                    mass=cup.mass),
                        SceneObject("can", can.mesh, place_on_table(can.mesh, 0.80, 0.10),
                                    collision=can.collision, mass=can.mass)], dynamic=True)
    run = PhysicsRunner(scene, config)
    p0, p1 = np.array([0.55, -0.25, 0.90]), np.array([0.70, -0.15, 0.90])
    q_ready = kin.limits.clamp(torch.tensor([DEFAULT_JOINTS[j] for j in kin.joint_names],
                                            dtype=kin.dtype))
    res = solve_ik(kin, torch.as_tensor(p0[None]), torch.as_tensor(quat_wxyz(np.eye(3)[None])),
                   q_init=q_ready, position_tol=1e-3, orientation_tol=1e-2, restarts=8,
                   generator=torch.Generator().manual_seed(0))
    q0 = res.q[0].numpy()
    run.reset(q0)
    grasp = np.eye(4)
    grasp[2, 3] = -0.5 * cup.extents[2]
    scene.set_object_pose("cup", run.tool_pose() @ grasp)
    run.grasp("cup")
    if spheres:
        run.spawn_spheres(spheres, (-0.025, -0.025, 0.006), (0.025, 0.025, 0.065),
                          frame=scene.object_pose("cup"))
    t, fwd = _stroke(kin, q0, p0, p1, 2.0)
    _, back = _stroke(kin, fwd[-1], p1, p0, 2.0)
    steps0, wall0, step0 = run.trace.physics_steps, run.trace.wall_s, run.trace.step_wall_s
    tic = time.perf_counter()
    for k in range(round(seconds / 2.0)):
        run.follow(t, fwd if k % 2 == 0 else back)
    wall = time.perf_counter() - tic
    steps = run.trace.physics_steps - steps0
    return {"ms_per_physics_step": 1e3 * (run.trace.wall_s - wall0) / steps,
            "ms_per_physx_step_alone": 1e3 * (run.trace.step_wall_s - step0) / steps,
            "wall_s_per_10s": 10.0 * wall / seconds, "physics_steps": steps,
            "contact_events": len(run.contacts.events)}


def pour_runs(task_file: str, seeds, executions: int, controls=("ground_truth",)) -> list[dict]:
    """The controls' pours in PhysX: one row per execution (seed, index, objects, wall s, ...)."""
    from skillprior.experiments.execution import control_plans, execution_seed, read_task_files
    from skillprior.sim.execute.executor import ExecutionConfig, Executor
    from skillprior.sim.tasks import get_task

    data = read_task_files({"pour": task_file})["pour"]
    task = get_task("pour")
    plans = control_plans(data, task, list(controls))
    ex = Executor(task, ExecutionConfig(png=False))
    rows = []
    for seed in seeds:
        for i in range(executions):
            scene = ex.prepare(execution_seed(seed, "pour", i), i)
            for control in controls:
                tic = time.perf_counter()
                result = ex.execute(scene, plans[control])
                wall = time.perf_counter() - tic
                (o,) = result.outcomes
                rows.append({"seed": seed, "execution": i, "control": control,
                             "objects": scene.describe()["objects"], "success": o.success,
                             "reason": o.reason, "grains": o.details.get("particles"),
                             "grains_in_bowl": o.details.get("particles_in_bowl"),
                             "mouth_offset": o.details.get("mouth_offset"),
                             "bowl_radius": o.details.get("bowl_radius"),
                             "wall_s": wall, "physics_steps": result.physics_steps,
                             "load_average_1min": os.getloadavg()[0]})
                print(json.dumps(rows[-1]), flush=True)
    return rows


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench_physics.json")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--spheres", type=int, default=40)
    ap.add_argument("--pour-data", default=None, help="a pour task file: time its rule pours")
    ap.add_argument("--pour-seeds", default="0,1")
    ap.add_argument("--pour-executions", type=int, default=3)
    ap.add_argument("--pour-controls", default="ground_truth")
    ap.add_argument("--skip-arm", action="store_true", help="only the pours")
    args = ap.parse_args(argv)
    stamp = machine_stamp()
    kin = arm_kinematics("right", 0.15)
    config = PhysicsConfig()
    cases = {"arm_moving": 0, f"arm_moving_{args.spheres}_spheres": args.spheres}
    out = {"physics_hz": config.physics_hz, "control_hz": config.control_hz,
           "seconds_of_motion": args.seconds, "repeats": args.repeats,
           **stamp, "cases": {}}
    for name, n in ({} if args.skip_arm else cases).items():
        runs = [one_run(kin, n, args.seconds, config) for _ in range(args.repeats)]
        out["cases"][name] = {
            "median_ms_per_physics_step": statistics.median(r["ms_per_physics_step"]
                                                            for r in runs),
            "median_ms_per_physx_step_alone": statistics.median(r["ms_per_physx_step_alone"]
                                                                for r in runs),
            "median_wall_s_per_10s_motion": statistics.median(r["wall_s_per_10s"]
                                                              for r in runs),
            "runs": runs}
    if args.pour_data:
        rows = pour_runs(args.pour_data, [int(x) for x in args.pour_seeds.split(",")],
                         args.pour_executions, args.pour_controls.split(","))
        out["pour"] = {"task_file": args.pour_data, "runs": rows,
                       "median_wall_s_per_pour": statistics.median(r["wall_s"] for r in rows),
                       "success": {c: statistics.mean(float(r["success"]) for r in rows
                                                      if r["control"] == c)
                                   for c in args.pour_controls.split(",")}}
    out["load_average_end"] = load_average()
    write_json_atomic(args.out, out)
    print(json.dumps({k: v for k, v in out.items() if k != "cases"}
                     | {n: {k: round(v, 4) for k, v in c.items() if k != "runs"}
                        for n, c in out["cases"].items()}
                     | ({"pour": {k: v for k, v in out["pour"].items() if k != "runs"}}
                        if "pour" in out else {})))
    return out


if __name__ == "__main__":
    main()

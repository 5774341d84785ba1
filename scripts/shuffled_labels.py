"""The shuffled-label control on a set of task files: does the meta prior's recall lead come
from transferred relevance or from its base rate?

    .venv/bin/python scripts/shuffled_labels.py --data-dir outputs/data \
        --out docs/runs/shuffled_labels --data-label "the main job's task files"

The feature-selection benchmark (``skillprior.experiments.feature_selection``, the experiments'
default SSVS settings, 10 repetitions, N = 5, oracle parts by default) twice: with the true
labels, and, task by task, with the meta prior learned from the other tasks' labels permuted at
random (the same count of relevant pairs on the wrong features; each task's skills still scored
against their true labels), as ``tests/test_world_priors.py`` does on its small rendered world.
Writes ``<out>/shuffled_labels.json`` (the trial means of each, and the settings) and
``<out>/run.json`` (date, machine, CPUs, load, the command) atomically; the last stdout line
is the JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import yaml

TASKS = ("place", "push", "tilt", "cut", "pour", "wipe")
"""The main job's six tasks, in its order (the order fixes the benchmark's demo draws)."""
SSVS_CONF = Path(__file__).resolve().parents[1] / "skillprior/conf/ssvs/collapsed.yaml"
SCORES = ("precision", "recall", "accuracy", "accuracy_none")


def measure(data_dir: Path, parts: str = "oracle", repetitions: int = 10, seed: int = 0,
            progress: bool = True) -> dict:
    """The control's trial means: ``{"true": {prior: scores}, "shuffled": {"meta": scores},
    "settings"}`` (scores: precision, recall, accuracy, accuracy_none)."""
    from skillprior.experiments.feature_selection import run_feature_selection
    from skillprior.learn.task_skills import load_skills

    files = {t: data_dir / f"{t}.h5" for t in TASKS}
    missing = [str(f) for f in files.values() if not f.is_file()]
    if missing:
        raise FileNotFoundError(f"task files missing: {', '.join(missing)}")
    ssvs = yaml.safe_load(SSVS_CONF.read_text())
    skills = load_skills(files, parts=parts)
    true = run_feature_selection(skills, repetitions=repetitions, seed=seed, ssvs=ssvs,
                                 progress=progress)["summary"]
    rng = np.random.default_rng(seed)
    shuffled = dict.fromkeys(SCORES, 0.0)
    for task in TASKS:
        relabelled = {}
        for name, sd in skills.items():
            if sd.task != task:  # the pool: another task's skill, its labels permuted
                labels = sd.labels.reshape(-1)[rng.permutation(sd.labels.size)]
                sd = dataclasses.replace(sd, labels=labels.reshape(sd.labels.shape))
            relabelled[name] = sd
        targets = [n for n, sd in relabelled.items() if sd.task == task]
        res = run_feature_selection(relabelled, targets=targets, priors=["meta"],
                                    repetitions=repetitions, seed=seed, ssvs=ssvs,
                                    progress=progress)["summary"]["meta"]
        weight = len(targets) / len(skills)  # trial means over every skill's trials
        for k in SCORES:
            shuffled[k] += weight * res[k]
    return {"true": {p: {k: true[p][k] for k in SCORES} for p in ("meta", "uniform")},
            "shuffled": {"meta": shuffled},
            "settings": {"parts": parts, "repetitions": repetitions, "seed": seed,
                         "n_demos": 5, "tasks": list(TASKS), "ssvs": ssvs,
                         "skills": list(skills)}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path, required=True, help="the six task files")
    parser.add_argument("--out", type=Path, required=True, help="folder for the JSON")
    parser.add_argument("--parts", default="oracle", choices=("oracle", "extracted"))
    parser.add_argument("--repetitions", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data-label", default=None,
                        help="how run.json names the task files (default: --data-dir)")
    args = parser.parse_args(argv)
    if args.repetitions < 1:
        parser.error(f"--repetitions must be >= 1, got {args.repetitions}")
    from skillprior.runs.folders import write_json_atomic
    from skillprior.runs.machine import load_average, machine_stamp

    stamp = machine_stamp()
    start, tic = datetime.now(UTC), time.perf_counter()
    try:
        result = measure(args.data_dir, args.parts, args.repetitions, args.seed)
    except (FileNotFoundError, ValueError) as err:
        print(f"shuffled_labels: {err}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - tic
    write_json_atomic(args.out / "shuffled_labels.json", result)
    write_json_atomic(args.out / "run.json", {
        "date": f"{start:%Y-%m-%d %H:%M:%S} UTC", "machine": stamp["machine"],
        "cpus": stamp["cpus"], "load_average_start": stamp["load_average_start"],
        "load_average_end": load_average(), "wall_s": wall,
        "command": f"python scripts/shuffled_labels.py --parts {args.parts} --repetitions "
                   f"{args.repetitions} --seed {args.seed}",
        "data_dir": args.data_label or str(args.data_dir)})
    print(json.dumps(result["true"] | {"shuffled_meta": result["shuffled"]["meta"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

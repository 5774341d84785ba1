"""The execution experiment over several seeds, and its table.

    python -m skillprior.apps.execution_seeds                         # seeds 0 1 2
    python -m skillprior.apps.execution_seeds --seeds 0 1 2 --jobs 2  # two at a time
    python -m skillprior.apps.execution_seeds --root outputs/execution_seeds/quick \\
        -- 'task.tasks=[place,push]' experiment.executions=1          # Hydra overrides
    python -m skillprior.apps.execution_seeds --collect               # the table only

Each seed runs as its own process of the experiment app, in ``<root>/seed<s>``; a complete seed
is not started again (:mod:`skillprior.runs.seeds`). Then ``<root>/seeds.json`` and
``<root>/seeds.md`` (:mod:`skillprior.reports.seeds`); the last stdout line is one JSON object
(``complete``, the two files, each seed's status); exit 1 unless every seed is complete.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from skillprior.reports.seeds import collect
from skillprior.runs.seeds import run_seeds

DEFAULT_ROOT = Path("outputs/execution_seeds/default")


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    overrides: list[str] = []
    if "--" in argv:
        k = argv.index("--")
        argv, overrides = argv[:k], argv[k + 1:]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--root", type=Path, default=DEFAULT_ROOT)
    parser.add_argument("--jobs", type=int, default=1, help="seeds run at once (default 1)")
    parser.add_argument("--collect", action="store_true", help="only write the table")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    if len(set(args.seeds)) != len(args.seeds) or any(s < 0 for s in args.seeds):
        parser.error(f"--seeds: distinct non-negative ints, got {args.seeds}")
    if not args.collect:
        run_seeds(args.root, args.seeds, args.jobs, overrides)
    result = collect(args.root, args.seeds)
    print(json.dumps({"complete": result["complete"], "seeds.json": str(args.root / "seeds.json"),
                      "seeds.md": str(args.root / "seeds.md"),
                      "status": {s["seed"]: s["status"] for s in result["seeds"]}}))
    return 0 if result["complete"] else 1


if __name__ == "__main__":
    sys.exit(main())

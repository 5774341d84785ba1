"""Write fake task files: small, fast stand-ins for the simulated demonstrations, with clear
relevance (:mod:`skillprior.sim.fake`).

    python -m skillprior.apps.fake --out outputs/data/fake   # six files, ~1 s

Prints ``<task>: <file>`` per task written.
"""

from __future__ import annotations

import argparse

from skillprior.sim.fake import TASK_NAMES, write_fake_tasks


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="Write fake task files (see the docstring).")
    parser.add_argument("--out", default="outputs/data/fake")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-per-set", type=int, default=5)
    parser.add_argument("--tasks", nargs="*", default=list(TASK_NAMES))
    args = parser.parse_args(argv)
    for task, path in write_fake_tasks(args.out, args.tasks, args.seed, args.n_per_set).items():
        print(f"{task}: {path}")


if __name__ == "__main__":
    main()

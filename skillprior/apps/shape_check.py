"""How much of the demonstrations' shape the object features explain, on the console.

    python -m skillprior.apps.shape_check outputs/data/place.h5
    python -m skillprior.apps.shape_check after/place.h5 --before before/place.h5 --png place.png
    python -m skillprior.apps.shape_check place --planned 10       # 10 planned demos per set

The statistic is :func:`skillprior.sim.teach.shape_check.shape_report`'s.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from skillprior.data import DatasetError, read_task
from skillprior.sim.tasks import get_task
from skillprior.sim.teach.shape_check import (
    FEATURE_SETS,
    HEADER,
    planned_shapes,
    plot_reports,
    report_lines,
    shape_report,
)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m skillprior.apps.shape_check",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("data", help="task file (HDF5) to measure, or a task name with --planned")
    ap.add_argument("--before", help="a task file of the same task to compare with")
    ap.add_argument("--planned", type=int, default=0, metavar="N",
                    help="measure N planned demos per object set of the task named by data")
    ap.add_argument("--png", help="write a bar chart here")
    ap.add_argument("--features", default="rule", choices=FEATURE_SETS)
    ap.add_argument("--shuffles", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    try:
        if args.planned:
            get_task(args.data)  # KeyError naming the known tasks
        before = [("before", shape_report(read_task(args.before), args.shuffles, args.seed))
                  ] if args.before else []
        demos = (planned_shapes(args.data, args.planned, args.seed) if args.planned
                 else read_task(args.data))
        rep = shape_report(demos, args.shuffles, args.seed,
                           **({"task": args.data} if args.planned else {}))
    except (KeyError, DatasetError) as err:  # an unknown task; a missing, damaged, old file
        ap.error(err.args[0] if isinstance(err, KeyError) else str(err))
    reports = [*before, ("after" if args.before else "demos", rep)]
    print(HEADER, *report_lines(reports), sep="\n")
    if args.png:
        plot_reports(reports, args.png, args.features)
    print(json.dumps({label: r["mean"] for label, r in reports}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Aggregate sweep and run directories into one table and the paper's bar charts (the logic:
:mod:`skillprior.reports.results`).

    python -m skillprior.apps.results outputs/multirun/feature_selection/fig8 [...]
    # → <first source>/aggregate/{results.csv, results.md, results.json, fig_*.png}

Prints the Markdown table and the files written; a source that is not a directory, or holds no
run, is refused naming it (exit 2).
"""

from __future__ import annotations

import argparse

from skillprior.reports.results import POOLED, aggregate, check_sources, markdown


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m skillprior.apps.results",
                                     description="Aggregate sweep/run directories.")
    parser.add_argument("sources", nargs="+", help="sweep directories or run directories")
    parser.add_argument("--out", default=None, help="output folder (default: <first>/aggregate)")
    parser.add_argument("--over", nargs="*", default=list(POOLED),
                        help="override keys pooled within a group (default: seed prior)")
    parser.add_argument("--no-plots", action="store_true")
    args = parser.parse_args(argv)
    try:
        check_sources(args.sources)
    except (FileNotFoundError, ValueError) as err:
        parser.error(str(err))
    agg = aggregate(args.sources, args.out, args.over, plots=not args.no_plots)
    print(markdown(agg, agg["sources"]))
    for f in agg["files"]:
        print(f"wrote {f}")
    if agg["partial"]:
        print("PARTIAL: some runs are missing or failed (listed above)")


if __name__ == "__main__":
    main()

"""Aggregate run directories into one table (CSV, Markdown, JSON) and the paper's bar charts.

    python -m skillprior.apps.results outputs/multirun/feature_selection/fig8 [...]
    # → <first source>/aggregate/{results.csv, results.md, results.json, fig_*.png}

Sources are Hydra sweep directories (holding ``multirun.yaml``) or single run directories.
For a sweep the EXPECTED jobs are the sweep's override combinations (expanded from
``multirun.yaml`` as Hydra's basic sweeper does); each is matched to the run directory whose
``.hydra/overrides.yaml`` holds the same overrides, and gets a status:

* ``complete`` — a valid metrics.json (:func:`skillprior.runs.folders.read_metrics`);
* ``failed`` — a failure.json (its error is listed);
* ``incomplete`` — the directory exists but holds neither (killed, or still running);
* ``missing`` — no directory at all (never started).

Runs are grouped by their overrides without the ``over`` keys (default ``seed`` and ``prior``):
each group is one configuration, whose trials are pooled over its runs (every run's repetitions,
each trial keeping its prior). A group with
any run not complete is **partial**: the table says so in a ``partial`` column and the Markdown
lists every missing, incomplete and failed run by its overrides — nothing is averaged over fewer
runs silently.

Rows (long format in the CSV): group × prior × unit (each skill, or each number of earlier skills
for the curriculum, then ``overall``) × metric → mean, std (± 1 std over the pooled trials), sem,
median (a goal-prediction mean can be dominated by one extrapolating trial), n.

Charts (PNG, matplotlib's Agg canvas): feature selection — accuracy, recall, precision per skill,
meta (red) vs uniform (blue) bars (and the calibrated meta prior, orange, where it ran) with
± 1 std error bars (paper Figs. 8–10), the accuracy chart with a dashed line at the accuracy of
selecting nothing (``accuracy_none``); goal prediction —
RMSE per skill and method with ± 1 standard error (Fig. 11's error bars); execution — success
rate per skill and prior (± 1 standard error); curriculum — recall
and precision vs the number of earlier skills (± 1 std band).

:func:`readme_table` renders the latest aggregate (or run) of an experiment next to the paper's
numbers, as Markdown for the README (each accuracy beside the accuracy of selecting nothing, the
paper's being 1 − its 9.97 % relevant; the sampled priors' power, mean posterior − prior over
relevant and irrelevant pairs, in a note); :func:`comparison_table` does so for given aggregates
(the main job's, one per kind of parts).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from skillprior.learn.scores import POWER, SCORES, mean_std
from skillprior.reports.paper import PAPER
from skillprior.runs.folders import (
    FAILURE_FILE,
    METRICS_FILE,
    read_metrics,
    write_json_atomic,
    write_text_atomic,
)

AGGREGATE_DIR = "aggregate"
POOLED = ("seed", "prior")
"""Override keys pooled within a group by default: seeds (repetitions), and priors (each trial
names its prior, so a ``-m prior=meta,uniform`` sweep's priors stand side by side)."""
RESULTS_JSON = "results.json"
UNITS = {"feature_selection": "skill", "goal_prediction": "skill", "curriculum": "n_earlier",
         "train": "skill", "execution": "skill"}
KEYS = {"feature_selection": (*SCORES, *POWER), "goal_prediction": ("rmse_cm", *SCORES),
        "curriculum": SCORES, "train": (*SCORES, "train_rmse_cm"),
        "execution": ("success", "goal_distance_cm")}
MARKDOWN_KEYS = {"goal_prediction": ("rmse_cm",),
                 "train": ("precision", "recall", "train_rmse_cm"),
                 "execution": ("success",)}
"""Columns of the Markdown table where not all keys (the CSV has all)."""
README_KEYS = {"goal_prediction": ("rmse_cm",), "execution": ("success",)}
"""Columns of :func:`readme_table` where not the feature-selection scores."""
SAMPLED_NAMES = ("meta", "uniform", "meta_calibrated")
"""The feature-selection charts' priors (sampled), in the bars' order as found."""
PERCENT = {"precision", "recall", "accuracy", "accuracy_none", "success"}
LABELS = {"rmse_cm": "goal RMSE", "success": "success rate",
          "accuracy_none": "accuracy selecting nothing"}
"""Column names of :func:`comparison_table` where not the key itself."""
COLOURS = {"meta": "tab:red", "uniform": "tab:blue", "ground_truth": "tab:green",
           "all": "tab:gray", "meta_calibrated": "tab:orange", "sabotaged": "tab:brown"}


# --------------------------------------------------------------------------------------------
# run records


@dataclass
class RunRecord:
    """One expected or found run: its directory (None if missing), overrides, status."""

    path: Path | None
    overrides: list[str]
    status: str  # complete | failed | incomplete | missing
    reason: str = ""
    metrics: dict | None = None

    @property
    def label(self) -> str:
        return " ".join(self.overrides) or "(no overrides)"


@dataclass
class Sweep:
    """A sweep directory's expected jobs (None for a single run) and its run records."""

    path: Path
    expected: list[list[str]] | None
    runs: list[RunRecord] = field(default_factory=list)


def _read_overrides(run_dir: Path) -> list[str]:
    path = run_dir / ".hydra" / "overrides.yaml"
    if not path.is_file():
        return []
    data = yaml.safe_load(path.read_text()) or []
    return [str(o) for o in data]


def run_record(run_dir: str | os.PathLike, overrides: list[str] | None = None) -> RunRecord:
    """The status of one run directory (see the module docstring)."""
    run_dir = Path(run_dir)
    overrides = _read_overrides(run_dir) if overrides is None else overrides
    if not run_dir.is_dir():
        return RunRecord(None, overrides, "missing", "no run directory")
    metrics, reason = read_metrics(run_dir)
    if metrics is not None:
        return RunRecord(run_dir, overrides, "complete", "", metrics)
    failure = run_dir / FAILURE_FILE
    if failure.is_file():
        try:
            err = json.loads(failure.read_text()).get("error", "unknown error")
        except ValueError:
            err = "failure.json unreadable"
        return RunRecord(run_dir, overrides, "failed", err)
    return RunRecord(run_dir, overrides, "incomplete", reason)


def expected_jobs(sweep_dir: str | os.PathLike) -> list[list[str]] | None:
    """The job overrides of a Hydra sweep (from its multirun.yaml), None if not a sweep dir."""
    path = Path(sweep_dir) / "multirun.yaml"
    if not path.is_file():
        return None
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    cfg = yaml.safe_load(path.read_text())
    hydra_cfg = cfg.get("hydra", {})
    args = [f"{k}={v}" for k, v in (hydra_cfg.get("sweeper", {}).get("params") or {}).items()]
    args += list(hydra_cfg.get("overrides", {}).get("task") or [])
    overrides = OverridesParser.create().parse_overrides(args)
    return [list(job) for batch in BasicSweeper.split_arguments(overrides, None)
            for job in batch]


def _key(overrides: Iterable[str]) -> tuple[str, ...]:
    return tuple(sorted(overrides))


def collect(sweep_dir: str | os.PathLike) -> Sweep:
    """Every expected job of a sweep with its status, plus run directories not expected."""
    sweep_dir = Path(sweep_dir)
    expected = expected_jobs(sweep_dir)
    found = {}
    for p in sorted(sweep_dir.rglob("overrides.yaml")):
        run_dir = p.parent.parent
        if p.parent.name == ".hydra" and AGGREGATE_DIR not in run_dir.relative_to(
                sweep_dir).parts:
            found.setdefault(_key(_read_overrides(run_dir)), []).append(run_dir)
    sweep = Sweep(sweep_dir, expected)
    if expected is None:
        if (sweep_dir / ".hydra").is_dir() or (sweep_dir / METRICS_FILE).is_file() or not found:
            sweep.runs.append(run_record(sweep_dir))  # a single run directory
        else:  # a folder of runs (e.g. outputs/<experiment>/<date>): every run found
            sweep.runs += [run_record(d, list(k)) for k, ds in found.items() for d in ds]
        return sweep
    for job in expected:
        dirs = found.get(_key(job)) or []
        sweep.runs.append(run_record(dirs.pop(0), list(job)) if dirs
                          else RunRecord(None, list(job), "missing", "never started"))
    for key, dirs in found.items():  # e.g. from an earlier, larger sweep into the same dir
        sweep.runs += [run_record(d, list(key)) for d in dirs]
    return sweep


# --------------------------------------------------------------------------------------------
# tables


def _split(override: str) -> tuple[str, str]:
    key, _, value = override.partition("=")
    return key.lstrip("+~"), value


def group_labels(records: Sequence[RunRecord], over: Sequence[str]) -> list[str]:
    """Each record's group: its values of the override keys that VARY across the records
    (those in ``over`` excepted), e.g. ``"ssvs=paper"``; ``"(all runs)"`` if none vary."""
    parsed = [dict(_split(o) for o in r.overrides) for r in records]
    keys = sorted({k for p in parsed for k in p} - set(over))
    varying = [k for k in keys if len({p.get(k) for p in parsed}) > 1]
    return [" ".join(f"{k}={p[k]}" for k in varying if k in p) or "(all runs)"
            for p in parsed]


def _fmt(v: float | None, metric: str, digits: int = 1, spread: bool = False) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if metric in POWER:  # posterior − prior: small, signed (a spread is not)
        return f"{v:.{digits + 2}f}" if spread else f"{v:+.{digits + 2}f}"
    return f"{100 * v:.{digits}f}" if metric in PERCENT else f"{v:.{digits + 1}f}"


def aggregate_records(records: Sequence[RunRecord], over: Sequence[str] = POOLED) -> dict:
    """Pool the complete runs' trials per group; rows of mean/std/n/sem; statuses listed."""
    complete = [r for r in records if r.status == "complete"]
    names = {r.metrics.get("experiment") for r in complete}
    if len(names) > 1:
        raise ValueError(f"the runs hold different experiments {sorted(names)}; aggregate "
                         "them separately")
    experiment = names.pop() if names else None
    unit = UNITS.get(experiment, "skill")
    keys = KEYS.get(experiment, SCORES)
    groups: dict[str, dict] = {}
    for r, label in zip(records, group_labels(records, over), strict=True):
        g = groups.setdefault(label, {"runs": [], "trials": [], "problems": []})
        g["runs"].append(r)
        if r.status == "complete":
            for t in r.metrics.get("trials", []):
                g["trials"].append({**t, "_run": str(r.path)})
        else:
            g["problems"].append({"overrides": r.overrides, "status": r.status,
                                  "reason": r.reason,
                                  "path": None if r.path is None else str(r.path)})
    rows = []
    for label, g in groups.items():
        n_runs, n_done = len(g["runs"]), sum(r.status == "complete" for r in g["runs"])
        g["partial"] = n_done < n_runs
        priors = list(dict.fromkeys(t["prior"] for t in g["trials"]))
        units = list(dict.fromkeys(t[unit] for t in g["trials"]))
        for p in priors:
            for u in [*units, "overall"]:
                sel = [t for t in g["trials"] if t["prior"] == p and (u == "overall"
                                                                        or t[unit] == u)]
                for k in keys:
                    st = mean_std(t.get(k) for t in sel)
                    sem = st["std"] / math.sqrt(st["n"]) if st["n"] > 1 else float("nan")
                    rows.append({"group": label, "prior": p, "unit": unit, "value": u,
                                 "metric": k, "mean": st["mean"], "std": st["std"],
                                 "sem": sem, "median": st["median"], "n": st["n"],
                                 "runs_complete": n_done,
                                 "runs_expected": n_runs, "partial": g["partial"]})
    return {
        "experiment": experiment, "unit": unit, "keys": list(keys), "over": list(over),
        "partial": any(g["partial"] for g in groups.values()),
        "groups": {label: {"runs_expected": len(g["runs"]),
                           "runs_complete": sum(r.status == "complete" for r in g["runs"]),
                           "partial": g["partial"], "problems": g["problems"],
                           "runs": [str(r.path) for r in g["runs"] if r.status == "complete"]}
                   for label, g in groups.items()},
        "rows": rows,
    }


def _lookup(rows, group, prior, value, metric):
    for r in rows:
        if (r["group"], r["prior"], str(r["value"]), r["metric"]) == (group, prior, str(value),
                                                                      metric):
            return r
    return None


def markdown(agg: Mapping, sources: Sequence[str] = ()) -> str:
    """The aggregate as Markdown: status first (partial, missing/failed runs), then tables."""
    exp = agg["experiment"] or "unknown"
    out = io.StringIO()
    out.write(f"# {exp}: aggregate\n\n")
    if sources:
        out.write("Sources: " + ", ".join(f"`{s}`" for s in sources) + "\n\n")
    for label, g in agg["groups"].items():
        out.write(f"## {label}\n\n")
        status = f"{g['runs_complete']} of {g['runs_expected']} runs complete"
        if g["partial"]:
            out.write(f"**PARTIAL: {status}; the numbers below are over the complete runs "
                      "only.**\n\n")
            for p in g["problems"]:
                where = f" (`{p['path']}`)" if p["path"] else ""
                reason = f": {p['reason']}" if p["reason"] else ""
                out.write(f"- {p['status']}: `{' '.join(p['overrides']) or '(no overrides)'}`"
                          f"{where}{reason}\n")
            out.write("\n")
        else:
            out.write(f"{status}.\n\n")
        rows = [r for r in agg["rows"] if r["group"] == label]
        if not rows:
            out.write("(no complete run)\n\n")
            continue
        priors = list(dict.fromkeys(r["prior"] for r in rows))
        values = list(dict.fromkeys(str(r["value"]) for r in rows))
        spread = "sem" if exp in ("goal_prediction", "execution") else "std"
        keys = MARKDOWN_KEYS.get(exp, agg["keys"])
        cols = [(k, p) for k in keys for p in priors]
        unit_note = "%" if any(k in PERCENT for k in keys) else ""
        out.write(f"| {agg['unit']} | " + " | ".join(f"{p} {k}" for k, p in cols) + " |\n")
        out.write("|---" * (len(cols) + 1) + "|\n")
        for v in values:
            cells = []
            for k, p in cols:
                r = _lookup(rows, label, p, v, k)
                cells.append("—" if r is None else
                             f"{_fmt(r['mean'], k)} ± {_fmt(r[spread], k, spread=True)}")
            name = f"**{v}**" if v == "overall" else v
            out.write(f"| {name} | " + " | ".join(cells) + " |\n")
        n = max(r["n"] for r in rows if str(r["value"]) == "overall")
        out.write(f"\nmean ± {'1 standard error' if spread == 'sem' else '1 std'} over "
                  f"{n} trials per prior"
                  + (f"; {unit_note}: {', '.join(k for k in keys if k in PERCENT)} in percent"
                     if unit_note else "")
                  + (", RMSE in cm" if any("rmse" in k for k in keys) else "") + ".\n\n")
    return out.getvalue()


def write_rows_csv(path: str | os.PathLike, rows: Sequence[Mapping]) -> Path:
    path = Path(path)
    fields = ["group", "prior", "unit", "value", "metric", "mean", "std", "sem", "median", "n",
              "runs_complete", "runs_expected", "partial"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return write_text_atomic(path, buf.getvalue())


def write_trials_csv(path: str | os.PathLike, trials: Sequence[Mapping]) -> Path:
    """One row per trial; nested values (selected features, demos) as JSON strings."""
    fields = list(dict.fromkeys(k for t in trials for k in t))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for t in trials:
        w.writerow({k: json.dumps(v) if isinstance(v, dict | list) else v for k, v in t.items()})
    return write_text_atomic(Path(path), buf.getvalue())


# --------------------------------------------------------------------------------------------
# charts


def _slug(label: str) -> str:
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", label).strip("_")
    return "" if label == "(all runs)" else s[:80]


def _figure(width=8.0, height=3.6):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def bar_chart(path: Path, rows: Sequence[Mapping], metric: str, priors: Sequence[str],
              values: Sequence[str], spread: str, title: str, baseline: str | None = None
              ) -> Path:
    """Grouped bars per ``values`` (skills), one bar per prior, error bars ± ``spread``;
    ``baseline``: a metric drawn as a black line across each group (its mean over the priors'
    trials, e.g. ``accuracy_none``, the accuracy of selecting nothing)."""
    import numpy as np

    fig = _figure(max(6.0, 0.9 * len(values) + 2))
    ax = fig.add_subplot(1, 1, 1)
    width = 0.8 / max(len(priors), 1)
    x = np.arange(len(values))
    scale = 100.0 if metric in PERCENT else 1.0
    for i, p in enumerate(priors):
        got = {str(r["value"]): r for r in rows if r["prior"] == p and r["metric"] == metric}
        mean = [scale * got[v]["mean"] if v in got and got[v]["n"] else np.nan for v in values]
        err = [scale * got[v][spread] if v in got and got[v]["n"] > 1 else 0.0 for v in values]
        err = [0.0 if not math.isfinite(e) else e for e in err]
        ax.bar(x + (i - (len(priors) - 1) / 2) * width, mean, width, yerr=err, capsize=3,
               label=p, color=COLOURS.get(p))
    if baseline is not None:
        base = [_pooled_mean(rows, baseline, priors, v) for v in values]
        ax.hlines([scale * b for b in base], x - 0.45, x + 0.45, colors="black",
                  linestyles="dashed", label=LABELS.get(baseline, baseline), zorder=3)
    ax.set_xticks(x)
    ax.set_xticklabels(values, rotation=30, ha="right")
    ax.set_ylabel(f"{metric} ({'%' if metric in PERCENT else 'cm'})")
    ax.set_title(title)
    if metric in PERCENT:
        ax.set_ylim(0, 105)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def _pooled_mean(rows: Sequence[Mapping], metric: str, priors: Sequence[str], value: str
                 ) -> float:
    """The n-weighted mean of ``metric`` over the priors' rows for one unit ``value``."""
    got = [r for r in rows if r["metric"] == metric and r["prior"] in priors
           and str(r["value"]) == value and r["n"]]
    n = sum(r["n"] for r in got)
    return sum(r["mean"] * r["n"] for r in got) / n if n else float("nan")


def curve_chart(path: Path, rows: Sequence[Mapping], metrics: Sequence[str],
                priors: Sequence[str], title: str) -> Path:
    """Metric vs the number of earlier skills, mean ± 1 std band, one line per prior."""
    import numpy as np

    fig = _figure(4.5 * len(metrics), 3.6)
    for j, m in enumerate(metrics):
        ax = fig.add_subplot(1, len(metrics), j + 1)
        for p in priors:
            pts = sorted((int(r["value"]), r) for r in rows
                         if r["prior"] == p and r["metric"] == m and r["value"] != "overall")
            if not pts:
                continue
            k = np.array([a for a, _ in pts])
            mean = np.array([100 * r["mean"] for _, r in pts])
            std = np.nan_to_num(np.array([100 * r["std"] for _, r in pts]))
            ax.plot(k, mean, "o-", label=p, color=COLOURS.get(p))
            ax.fill_between(k, mean - std, mean + std, alpha=0.2, color=COLOURS.get(p))
        ax.set_xlabel("earlier skills")
        ax.set_ylabel(f"{m} (%)")
        ax.set_ylim(0, 105)
        ax.set_title(f"{title}: {m}")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def charts(agg: Mapping, out_dir: Path) -> list[Path]:
    """The PNG charts of an aggregate (see the module docstring)."""
    exp, paths = agg["experiment"], []
    for label in agg["groups"]:
        rows = [r for r in agg["rows"] if r["group"] == label]
        if not rows:
            continue
        slug = _slug(label)
        suffix = f"_{slug}" if slug else ""
        priors = list(dict.fromkeys(r["prior"] for r in rows))
        values = list(dict.fromkeys(str(r["value"]) for r in rows))
        partial = " (PARTIAL)" if agg["groups"][label]["partial"] else ""
        if exp == "curriculum":
            paths.append(curve_chart(out_dir / f"fig_curriculum{suffix}.png", rows,
                                     ("recall", "precision"), priors, f"curriculum{partial}"))
            continue
        if exp == "goal_prediction":
            paths.append(bar_chart(out_dir / f"fig_goal_rmse{suffix}.png", rows, "rmse_cm",
                                   priors, values, "sem",
                                   f"goal prediction error (± 1 s.e.){partial}"))
            continue
        if exp == "execution":
            paths.append(bar_chart(out_dir / f"fig_execution{suffix}.png", rows, "success",
                                   priors, values, "sem",
                                   f"skill execution success rate (± 1 s.e.){partial}"))
            continue
        for m in ("accuracy", "recall", "precision"):
            shown = [p for p in priors if p in SAMPLED_NAMES] or priors
            paths.append(bar_chart(out_dir / f"fig_{m}{suffix}.png", rows, m, shown, values,
                                   "std", f"feature selection {m} (± 1 std){partial}",
                                   baseline="accuracy_none" if m == "accuracy" else None))
    return paths


# --------------------------------------------------------------------------------------------
# entry points


def check_sources(sources: str | os.PathLike | Sequence[str | os.PathLike]) -> list[Path]:
    """``sources`` as paths; FileNotFoundError for one that is not a directory, ValueError for
    one that holds no run (a typo'd sweep_id or, say, the data folder would otherwise be
    "aggregated" into an empty table with an aggregate/ folder written into it)."""
    if isinstance(sources, str | os.PathLike):
        sources = [sources]
    sources = [Path(s) for s in sources]
    if not sources:
        raise ValueError("no sources given: name sweep or run directories")
    for s in sources:
        if not s.is_dir():
            raise FileNotFoundError(f"{s}: no such directory (give a sweep directory, "
                                    "outputs/multirun/<experiment>/<sweep_id>, or a run "
                                    "directory)")
        markers = ("multirun.yaml", ".hydra", METRICS_FILE, FAILURE_FILE)
        if not any((s / m).exists() for m in markers) and not any(
                p.parent.name == ".hydra" for p in s.rglob("overrides.yaml")):
            raise ValueError(f"{s}: holds no runs (no multirun.yaml, .hydra/, {METRICS_FILE} "
                             f"or {FAILURE_FILE}, and no run directories below it)")
    return sources


def aggregate(sources: str | os.PathLike | Sequence[str | os.PathLike],
              out_dir: str | os.PathLike | None = None, over: Sequence[str] = POOLED,
              plots: bool = True) -> dict:
    """Aggregate sweep and/or run directories; write CSV, Markdown, JSON and PNGs to
    ``out_dir`` (default ``<first source>/aggregate``). Returns the aggregate with ``files``."""
    sources = check_sources(sources)
    records = [r for s in sources for r in collect(s).runs]
    agg = aggregate_records(records, over)
    out = Path(out_dir) if out_dir is not None else sources[0] / AGGREGATE_DIR
    out.mkdir(parents=True, exist_ok=True)
    files = [write_rows_csv(out / "results.csv", agg["rows"]),
             write_text_atomic(out / "results.md", markdown(agg, [str(s) for s in sources]))]
    if plots and agg["rows"]:
        files += charts(agg, out)
    agg["sources"] = [str(s) for s in sources]
    agg["files"] = [str(f) for f in files] + [str(out / RESULTS_JSON)]
    write_json_atomic(out / RESULTS_JSON, agg)
    return agg


def _latest(root: Path, experiment: str) -> tuple[dict, str] | None:
    """The newest aggregate results.json, else the newest complete run, of ``experiment``."""
    best = None
    for p in root.rglob(RESULTS_JSON):
        try:
            agg = json.loads(p.read_text())
        except ValueError:
            continue
        if agg.get("experiment") == experiment and (best is None or p.stat().st_mtime > best[0]):
            best = (p.stat().st_mtime, agg, str(p))
    if best is not None:
        return best[1], best[2]
    runs = []
    for p in root.rglob(METRICS_FILE):
        rec = run_record(p.parent)
        if rec.status == "complete" and rec.metrics.get("experiment") == experiment:
            runs.append((p.stat().st_mtime, rec))
    if not runs:
        return None
    rec = max(runs, key=lambda x: x[0])[1]
    return aggregate_records([rec]), str(rec.path)


def comparison_table(experiment: str, aggregates: Mapping[str | None, tuple[Mapping, str]],
                     group: str | None = None) -> str:
    """Markdown: per source and prior, our overall means ± spread beside the paper's numbers.

    ``aggregates``: label (e.g. ``"extracted"``; None for a single unlabelled source) → (an
    aggregate as :func:`aggregate_records` returns it, where it came from). A labelled table
    gets a first ``parts`` column. Each source adds a note with its runs, trials, origin and,
    if partial, a **PARTIAL** mark.
    """
    paper = PAPER.get(experiment, {})
    keys = list(README_KEYS.get(experiment, SCORES))
    nothing = 1.0 - PAPER["relevant_fraction"]  # the paper's 9.97 % relevant: 90.0 %
    unit = "%" if keys[0] in PERCENT else "cm"
    spread = "sem" if experiment in ("goal_prediction", "execution") else "std"
    labelled = any(label is not None for label in aggregates)
    out = io.StringIO()
    head = ["parts"] if labelled else []
    names = [LABELS.get(k, k) for k in keys]
    head += ["prior"] + [c for k in names for c in (f"{k} ({unit}), ours", f"{k}, paper")]
    out.write("| " + " | ".join(head) + " |\n" + "|---" * len(head) + "|\n")
    notes = []
    for label, (agg, where) in aggregates.items():
        name = group or next(iter(agg["groups"]))
        rows = [r for r in agg["rows"] if r["group"] == name and r["value"] == "overall"]
        for p in dict.fromkeys(r["prior"] for r in rows):
            cells = [label] if labelled else []
            cells.append(p)
            for k in keys:
                r = next((r for r in rows if r["prior"] == p and r["metric"] == k), None)
                theirs = nothing if k == "accuracy_none" else paper.get(p, {}).get(k)
                ours = "—" if r is None else (f"{_fmt(r['mean'], k)} ± "
                                              f"{_fmt(r[spread], k, spread=True)}")
                cells += [ours, _fmt(theirs, k)]
            out.write("| " + " | ".join(str(c) for c in cells) + " |\n")
        g = agg["groups"][name]
        n = max((r["n"] for r in rows if r["metric"] in keys), default=0)
        note = (f"{f'{label}: ' if labelled else ''}{g['runs_complete']} of "
                f"{g['runs_expected']} runs, {n} trials per prior "
                f"(± 1 {'s.e.' if spread == 'sem' else 'std'}), from `{where}`")
        if g["partial"]:
            note += " — **PARTIAL** (some runs missing or failed)"
        notes.append(note)
        power = _power_note(rows)
        if power:
            notes.append(f"{f'{label}: ' if labelled else ''}{power}")
    out.write("\n" + ";\n".join(notes) + ".\n")
    return out.getvalue()


def _power_note(rows: Sequence[Mapping]) -> str:
    """The sampled priors' mean (posterior − prior) over relevant / irrelevant pairs."""
    parts = []
    for p in dict.fromkeys(r["prior"] for r in rows):
        got = {r["metric"]: r for r in rows if r["prior"] == p and r["metric"] in POWER}
        if all(k in got and got[k]["n"] for k in POWER):
            parts.append(f"{p} {_fmt(got[POWER[0]]['mean'], POWER[0])} relevant, "
                         f"{_fmt(got[POWER[1]]['mean'], POWER[1])} irrelevant")
    if not parts:
        return ""
    return ("mean posterior − prior inclusion probability over the trials: "
            + "; ".join(parts))


def readme_table(root: str | os.PathLike = "outputs", experiment: str = "feature_selection",
                 group: str | None = None) -> str:
    """Markdown: our latest numbers of ``experiment`` (overall means ± spread) beside the
    paper's (:func:`comparison_table`).

    Looks for the newest aggregate (``results.json``) under ``root``, else the newest complete
    run; says so when there is none or when the aggregate is partial.
    """
    found = _latest(Path(root), experiment)
    if found is None:
        return f"_No {experiment} results under `{root}` yet._\n"
    return comparison_table(experiment, {None: found}, group)

"""Run directories: atomic metrics, resuming finished runs, recording failed ones.

Every run (a Hydra run directory) ends with exactly one of

* ``metrics.json`` — ``{"format": "skillprior.metrics/1", "status": "complete", "experiment",
  "config" (the resolved job config), "started", "finished", "wall_s", "summary", ...}``,
  written atomically (temporary file in the same folder, fsync, ``os.replace``), so a killed
  run never leaves a half-written one;
* ``failure.json`` — ``{"status": "failed", "error", "traceback", "config", ...}`` when the
  computation raised (the exception is re-raised, so Hydra reports the job as failed too).

Before computing, a run writes ``attempt.json`` (``{"attempt": k, "pid", "host", "started"}``):
which process works on it, and how many times it has been computed; a run killed mid-way has
it but neither of the files above. ``metrics.json`` repeats ``attempt``.

:func:`run_once` is the resume logic: if the run directory already holds a **valid** metrics.json
(parses, format and status right, the experiment's required keys present, its artefacts on disk)
whose config equals the current one (ignoring :data:`IGNORED_KEYS`, which do not change
results), it logs ``skipping <dir>: ...`` and returns the stored metrics without computing.
Anything else — no file, a corrupt or truncated one, another config — is recomputed, and the
reason is logged. So a killed sweep, relaunched with the same command (and the same
``sweep_id``, hence the same run directories), redoes only the unfinished runs.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import math
import os
import secrets
import shutil
import socket
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from contextlib import suppress
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

FORMAT = "skillprior.metrics/1"
METRICS_FILE = "metrics.json"
FAILURE_FILE = "failure.json"
ATTEMPT_FILE = "attempt.json"
IGNORED_KEYS = ("progress", "sweep_id")
"""Top-level config keys that do not change a run's results (not compared on resume)."""


def clean_json(x: Any) -> Any:
    """``x`` as strict JSON values: non-finite floats → None, numpy → Python, tuples → lists."""
    if isinstance(x, Mapping):
        return {str(k): clean_json(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [clean_json(v) for v in x]
    if hasattr(x, "tolist") and not isinstance(x, str | bytes):  # numpy arrays and scalars
        return clean_json(x.tolist())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Path):
        return str(x)
    return x


def dumps(x: Any, **kw) -> str:
    """Strict JSON (no NaN/Infinity tokens) of :func:`clean_json` (``x``)."""
    return json.dumps(clean_json(x), allow_nan=False, **kw)


def write_json_atomic(path: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as strict JSON to ``path`` atomically (tmp + fsync + os.replace)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(dumps(obj, indent=1))
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with suppress(FileNotFoundError):
            tmp.unlink()
        raise
    return path


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{os.getpid()}.tmp"
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path


def copy_file_atomic(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    """Copy the file ``src`` to ``dst`` through a temporary file and a rename (a reader never
    sees half a file); raises FileNotFoundError naming ``src`` if it is not a file."""
    src, dst = Path(src), Path(dst)
    if not src.is_file():
        raise FileNotFoundError(f"{src} is missing")
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.parent / f".{dst.name}.{os.getpid()}.tmp"
    shutil.copyfile(src, tmp)
    os.replace(tmp, dst)
    return dst


def comparable(config: Mapping) -> dict:
    """The part of a job config that determines its results."""
    return {k: v for k, v in clean_json(config).items() if k not in IGNORED_KEYS}


def read_metrics(run_dir: str | os.PathLike, required: Iterable[str] = ("summary",)
                 ) -> tuple[dict | None, str]:
    """(metrics, "") if ``run_dir/metrics.json`` is complete and valid, else (None, reason)."""
    path = Path(run_dir) / METRICS_FILE
    if not path.is_file():
        return None, "no metrics.json"
    try:
        metrics = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as err:
        return None, f"metrics.json is not valid JSON ({err})"
    if not isinstance(metrics, dict):
        return None, "metrics.json does not hold a JSON object"
    if metrics.get("format") != FORMAT:
        return None, f"metrics.json has format {metrics.get('format')!r}, expected {FORMAT!r}"
    if metrics.get("status") != "complete":
        return None, f"metrics.json has status {metrics.get('status')!r}"
    missing = [k for k in ("config", *required) if k not in metrics]
    if missing:
        return None, f"metrics.json lacks {missing}"
    summary = metrics.get("summary")
    if "summary" in required and (not isinstance(summary, dict) or not summary):
        return None, "metrics.json has an empty summary"
    absent = [a for a in metrics.get("artefacts", []) if not (Path(run_dir) / a).is_file()]
    if absent:
        return None, f"artefacts {absent} are missing"
    return metrics, ""


def finished_metrics(run_dir: str | os.PathLike, config: Mapping,
                     required: Iterable[str] = ("summary",)) -> tuple[dict | None, str]:
    """The stored metrics if the run is complete, valid and has the same config."""
    metrics, reason = read_metrics(run_dir, required)
    if metrics is None:
        return None, reason
    if comparable(metrics["config"]) != comparable(config):
        old, new = comparable(metrics["config"]), comparable(config)
        diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        return None, f"metrics.json was computed with another config (differs in {diff})"
    return metrics, ""


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _start_attempt(run_dir: Path, started: str) -> int:
    """Record that this process starts computing the run: ``attempt.json`` = ``{"attempt": k,
    "pid", "host", "started"[, "slurm_job_id"]}``, k counting the computations of this run
    directory (1 for the first; a relaunch after a kill or a failure adds one). Returns k."""
    previous = 0
    with suppress(OSError, ValueError, TypeError, KeyError):
        previous = int(json.loads((run_dir / ATTEMPT_FILE).read_text(encoding="utf-8"))["attempt"])
    attempt = previous + 1
    record = {"attempt": attempt, "pid": os.getpid(), "host": socket.gethostname(),
              "started": started}
    env = os.environ
    if env.get("SLURM_JOB_ID"):  # inside a SLURM job: which one (scancel <id>); an array task
        # as <array id>_<task> (its own job id may equal the array's, which names them all)
        record["slurm_job_id"] = (f"{env['SLURM_ARRAY_JOB_ID']}_{env['SLURM_ARRAY_TASK_ID']}"
                                  if env.get("SLURM_ARRAY_JOB_ID") else env["SLURM_JOB_ID"])
    write_json_atomic(run_dir / ATTEMPT_FILE, record)
    return attempt


def run_once(run_dir: str | os.PathLike, config: Mapping, compute: Callable[[], dict],
             experiment: str, required: Iterable[str] = ("summary",)) -> tuple[dict, bool]:
    """Compute a run's metrics unless a valid metrics.json with the same config exists.

    ``compute()`` returns the result dict (with ``summary``; an ``artefacts`` list of paths
    relative to ``run_dir`` is checked on resume). Returns (metrics, skipped). On an exception
    writes ``failure.json`` and re-raises.
    """
    run_dir = Path(run_dir)
    required = tuple(required)
    stored, reason = finished_metrics(run_dir, config, required)
    if stored is not None:
        log.info("skipping %s: metrics.json is complete and has the same config", run_dir)
        return stored, True
    if (run_dir / METRICS_FILE).exists():
        log.warning("recomputing %s: %s", run_dir, reason)
    run_dir.mkdir(parents=True, exist_ok=True)
    with suppress(FileNotFoundError):
        (run_dir / FAILURE_FILE).unlink()
    started, tic = _now(), time.perf_counter()
    attempt = _start_attempt(run_dir, started)
    try:
        result = compute()
    except BaseException as err:
        write_json_atomic(run_dir / FAILURE_FILE, {
            "format": FORMAT, "status": "failed", "experiment": experiment,
            "error": f"{type(err).__name__}: {err}", "traceback": traceback.format_exc(),
            "config": config, "started": started, "failed": _now(),
            "wall_s": time.perf_counter() - tic, "attempt": attempt})
        log.error("run %s failed: %s: %s (see %s)", run_dir, type(err).__name__, err,
                  run_dir / FAILURE_FILE)
        raise
    metrics = {"format": FORMAT, "status": "complete", "experiment": experiment,
               "config": config, "started": started, "finished": _now(),
               "wall_s": time.perf_counter() - tic, "attempt": attempt, **result}
    write_json_atomic(run_dir / METRICS_FILE, metrics)
    return clean_json(metrics), False

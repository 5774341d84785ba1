"""The parts of one task: extracted from every demonstration, matched across them, cached on disk.

    parts = task_parts(read_task("outputs/data/pour.h5"))   # TaskParts(matched, report, seconds)

Extraction (:func:`extract_parts` per demo, then :func:`match_parts`) takes a minute or more per
task, and the part evaluation, every experiment with extracted parts and the execution
experiment each need it for the same task files. :func:`task_parts` therefore keeps each result
in a cache directory, keyed by a digest of everything the result depends on:

* the demonstrations' object tracks and times and the file's static environment;
* ``mode``, the :class:`PartConfig` and whether the environment is used;
* the source of :mod:`skillprior.perception` itself, so that a code change is a cache miss.

The cache directory is ``$SKILLPRIOR_CACHE_DIR/parts`` (default ``~/.cache/skillprior/parts``);
``cache=False`` bypasses it. An entry is an ``.npz`` of plain arrays (its structure a JSON
document of them, read back into :class:`PartSet`, :class:`PartEstimate` and
:class:`MatchReport` only), read with ``allow_pickle=False``: a shared cache folder cannot be
made to run code. Entries are written atomically (a crashed write leaves no entry), and an
entry that cannot be read (truncated, of an older format, or holding anything else) is
recomputed and replaced.

The demos are independent, so a task's extraction runs them in ``workers`` processes
(``workers=None``: ``$SKILLPRIOR_PART_WORKERS``, else the default of :func:`part_workers`: 1 in
a process that is itself a pool's worker, as every job of Hydra's joblib launcher is, else the
job's cores, at most 2; never more than the number of demos; 1 runs them in this process). The
result is the same whatever the number (each demo's extraction is deterministic; the workers'
warnings are passed on in demo order). The processes come from one pool per process
(``forkserver``: no fork of a process that holds OpenMP or BLAS threads), started at the first
use and kept for the next task. As with any such pool, a script that extracts parts at its top
level needs an ``if __name__ == "__main__":`` guard (the workers import the main module:
without it each one stops with multiprocessing's RuntimeError, which names the guard); where
the pool fails the demos are extracted in this process, with a logged warning.

Speed (``scripts/bench_parts.py``, the six task files of the main job of 2026-12-15, seed 0,
15 demos each, the pipeline's ``single_view_tracked`` inputs, one BLAS thread; a shared 2-core
machine, load 2.0-3.5): 84.1 s (74.7 s CPU) before the changes of that day, 70.6 s (68.0 s
CPU) after, in one process; every part's point labels, masks and estimates array-equal before
and after on all six tasks. Holding both cores: 32.8 s with two workers against 64.9 s in one
process, run right after it (cut 4.8 / 8.1 s, place 2.0 / 3.8, pour 5.5 / 11.6, push 3.8 /
7.4, tilt 4.0 / 7.5, wipe 12.8 / 26.5; the same mean part IoUs). Where the time goes
(cProfile, one process): the mixture fits of GrabCut's k-means re-fit 58 % (7326 fits, 64640
EM steps, 6816 k-means runs: the arithmetic of the re-fit, ``skillprior.perception.mixture``),
`edge_normals` 13 % (its ball searches and neighbourhood covariances), the interaction tests
8 %, the min-cuts 4 %.
"""

from __future__ import annotations

import atexit
import dataclasses
import functools
import hashlib
import json
import logging
import multiprocessing
import os
import tempfile
import time
import warnings
from collections import Counter
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skillprior.cores import available_cores, job_budget
from skillprior.perception.environment import environment_clouds
from skillprior.perception.part_matching import MatchReport, match_parts
from skillprior.perception.part_sets import PartConfig, PartEstimate, PartSet, PerceptionWarning
from skillprior.perception.parts import extract_parts

log = logging.getLogger(__name__)

CACHE_ENV = "SKILLPRIOR_CACHE_DIR"
WORKERS_ENV = "SKILLPRIOR_PART_WORKERS"
MAX_WORKERS = 2  # the machine the pipeline is sized for has two cores
FORMAT = 2  # bump when TaskParts changes shape (2: arrays in an .npz, no pickle)
_STORED = {cls.__name__: cls for cls in (PartSet, PartEstimate, MatchReport)}
"""The classes an entry may hold (built from their fields; nothing else is constructed)."""


@dataclass(frozen=True)
class TaskParts:
    """One task's matched parts: per demo {object key: PartSet}, the match report, and the
    extraction's wall time per demo (s; those of the run that filled the cache)."""

    matched: list[dict[str, PartSet]]
    report: MatchReport
    seconds: list[float]
    cached: bool = False  # read from the cache rather than computed now


def cache_dir() -> Path:
    """Where part extractions are cached (``$SKILLPRIOR_CACHE_DIR/parts``)."""
    root = os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "skillprior"
    return Path(root) / "parts"


@functools.cache
def _source_digest() -> str:
    h = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _update(h, x) -> None:
    a = np.ascontiguousarray(x)
    h.update(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())


def cache_key(data, mode: str, config: PartConfig, environment: bool) -> str:
    """Hex digest of everything the extraction of ``data``'s parts depends on."""
    h = hashlib.sha256(f"v{FORMAT}|{mode}|{config!r}|{environment}|".encode())
    h.update(_source_digest().encode())
    h.update(repr(data.attrs.get("environment") if environment else None).encode())
    for demo in data.demos:
        _update(h, demo.time)
        for key in sorted(demo.objects, key=lambda k: int(k[1:])):  # o1, o2, .., o10
            track = demo.objects[key]
            h.update(key.encode())
            for x in (track.points, track.normals, track.pose, track.gt_part):
                _update(h, x)
    return h.hexdigest()


def part_workers(workers: int | None = None, n_demos: int | None = None) -> int:
    """The number of processes a task's extraction uses; never more than ``n_demos``.

    ``workers`` if given, else ``$SKILLPRIOR_PART_WORKERS`` if set (an explicit count wins),
    else the default, fixed so that parallel jobs do not oversubscribe the cores:

    * 1 in a process that a process pool started (``multiprocessing.parent_process()``: every
      job of Hydra's joblib launcher runs in such a loky worker, beside its sibling jobs);
    * else the job's cores, at most `MAX_WORKERS`, so 1 where that leaves fewer than 2: the
      sweep's thread budget per job or SLURM's allocation where one is set
      (:func:`skillprior.cores.job_budget`), else the CPUs this process may run on (its
      affinity mask, :func:`skillprior.cores.available_cores`).

    Raises ValueError on a count below 1 or a non-integer variable."""
    if workers is None:
        raw = os.environ.get(WORKERS_ENV)
        if raw:
            try:
                workers = int(raw)
            except ValueError:
                raise ValueError(f"{WORKERS_ENV} must be an integer, got {raw!r}") from None
        elif multiprocessing.parent_process() is not None:
            workers = 1
        else:
            workers = min(MAX_WORKERS, job_budget()[0] or available_cores())
    if workers < 1:
        raise ValueError(f"the number of part extraction workers must be at least 1, got "
                         f"{workers}")
    return workers if n_demos is None else max(1, min(workers, n_demos))


def _extract_demo(objects, time_, config: PartConfig, mode: str, env
                  ) -> tuple[dict[str, PartSet], float, list[warnings.WarningMessage]]:
    """One demo's `extract_parts`, its wall seconds and the warnings it raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        start = time.perf_counter()
        parts = extract_parts(objects, time_, config=config, mode=mode, environment=env)
        seconds = time.perf_counter() - start
    return parts, seconds, [warnings.WarningMessage(w.message, w.category, w.filename,
                                                    w.lineno) for w in caught]


def _arrays(objects: Mapping) -> dict[str, dict[str, np.ndarray]]:
    """The fields `extract_parts` reads of each object track (what a worker is sent)."""
    def get(o, f):
        return o.get(f) if isinstance(o, Mapping) else getattr(o, f, None)

    return {k: {f: get(o, f) for f in ("points", "normals", "pose", "time", "gt_part")
                if get(o, f) is not None} for k, o in objects.items()}


_POOL: tuple[int, ProcessPoolExecutor] | None = None


def _pool(workers: int) -> ProcessPoolExecutor:
    """The process pool of ``workers`` processes (one per process, replaced when the count
    changes; shut down at exit)."""
    global _POOL
    if _POOL is None or _POOL[0] != workers:
        if _POOL is not None:
            _POOL[1].shutdown()
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["skillprior.perception.parts"])
        _POOL = (workers, ProcessPoolExecutor(workers, mp_context=ctx))
    return _POOL[1]


@atexit.register
def _shutdown_pool() -> None:
    global _POOL
    if _POOL is not None:
        _POOL[1].shutdown(cancel_futures=True)
        _POOL = None


def _demo_results(jobs: list, config: PartConfig, mode: str, env, n: int, task: str):
    """`_extract_demo`'s results in the demos' order, each yielded as soon as it is done (so a
    progress bar over them moves with the work), from ``n`` worker processes when ``n > 1``;
    the demos left when the workers fail are extracted in this process."""
    done = 0
    if n > 1:
        try:
            pool = _pool(n)
            futures = [pool.submit(_extract_demo, o, t, config, mode, env) for o, t in jobs]
            for future in futures:
                yield future.result()
                done += 1
        except BrokenProcessPool as err:  # e.g. a script without a __main__ guard
            _shutdown_pool()
            log.warning("the part extraction's worker processes failed (%s); extracting the "
                        "demos of %s in this process", err, task)
    for o, t in jobs[done:]:
        yield _extract_demo(o, t, config, mode, env)


def extract_task_parts(data, mode: str = "grabcut", config: PartConfig | None = None,
                       environment: bool = True, progress: bool = False,
                       workers: int | None = None) -> TaskParts:
    """Extract every demo's parts (with the file's environment when ``environment``) and match
    them across the demos; no cache. ``workers``: processes over the demos (`part_workers`;
    the result does not depend on it)."""
    from tqdm import tqdm

    config = config or PartConfig()
    env = environment_clouds(data.attrs.get("environment")) if environment else {}
    n = part_workers(workers, len(data.demos))
    jobs = [(_arrays(demo.objects), demo.time) for demo in data.demos]
    results = _demo_results(jobs, config, mode, env, n, data.task)
    per_demo, seconds = [], []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for parts, sec, demo_warnings in tqdm(results, total=len(jobs),
                                              desc=f"parts {data.task}", disable=not progress):
            per_demo.append(parts)
            seconds.append(sec)
            for w in demo_warnings:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        matched, report = match_parts(per_demo)
    # An object that never interacts (a distractor, usually) is reported once per task, not
    # once per demo (_warn_without_parts); every other warning is passed on.
    for w in caught:
        if not (issubclass(w.category, PerceptionWarning) and "never interacts" in str(w.message)):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    _warn_without_parts(data, report)
    return TaskParts(matched, report, seconds)


def _warn_without_parts(data, report: MatchReport) -> None:
    for key, n in sorted(Counter(k for _, k in report.without_parts).items()):
        warnings.warn(f"{data.task}: {key} never interacts with another object or the "
                      f"environment in {n} of {len(data.demos)} demos, so it has no parts "
                      "there", PerceptionWarning, stacklevel=3)


class _Arrays:
    """Encodes an entry as JSON-able values and a list of arrays (tagged ``{"__kind__": ...}``:
    arrays, numpy scalars, tuples, dicts with any keys, the dataclasses of :data:`_STORED`)."""

    def __init__(self) -> None:
        self.arrays: list[np.ndarray] = []

    def _array(self, kind: str, a: np.ndarray) -> dict:
        if a.dtype.hasobject:
            raise TypeError(f"cannot store an array of dtype {a.dtype} without pickle")
        self.arrays.append(a)
        return {"__kind__": kind, "index": len(self.arrays) - 1}

    def encode(self, x):
        if isinstance(x, np.ndarray):
            return self._array("array", x)
        if isinstance(x, np.generic):
            return self._array("scalar", np.asarray(x))
        if x is None or isinstance(x, bool | int | float | str):
            return x
        if isinstance(x, list):
            return [self.encode(v) for v in x]
        if isinstance(x, tuple):
            return {"__kind__": "tuple", "items": [self.encode(v) for v in x]}
        if isinstance(x, Mapping):
            return {"__kind__": "dict",
                    "items": [[self.encode(k), self.encode(v)] for k, v in x.items()]}
        name = type(x).__name__
        if dataclasses.is_dataclass(x) and _STORED.get(name) is type(x):
            return {"__kind__": "dataclass", "class": name,
                    "fields": {f.name: self.encode(getattr(x, f.name))
                               for f in dataclasses.fields(x) if f.init}}
        raise TypeError(f"cannot store a {type(x).__qualname__} in the part cache")


def _decode(x, arrays: Mapping[str, np.ndarray]):
    """The value :meth:`_Arrays.encode` encoded (``arrays``: the ``.npz``'s, ``a<index>``);
    ValueError on anything it does not write."""
    if isinstance(x, list):
        return [_decode(v, arrays) for v in x]
    if not isinstance(x, dict):
        return x
    kind = x.get("__kind__")
    if kind in ("array", "scalar"):
        a = arrays[f"a{int(x['index'])}"]
        return a[()] if kind == "scalar" else a
    if kind == "tuple":
        return tuple(_decode(v, arrays) for v in x["items"])
    if kind == "dict":
        return {_decode(k, arrays): _decode(v, arrays) for k, v in x["items"]}
    if kind == "dataclass" and x.get("class") in _STORED:
        return _STORED[x["class"]](**{k: _decode(v, arrays) for k, v in x["fields"].items()})
    raise ValueError(f"not a part cache value: {str(x)[:80]}")


def _write_entry(path: Path, entry: dict) -> None:
    """``entry`` as ``path`` (an ``.npz``: ``entry``, its JSON as UTF-8 bytes, and ``a<i>``,
    its arrays), written atomically."""
    packer = _Arrays()
    document = json.dumps(packer.encode(entry)).encode()
    arrays = {f"a{i}": a for i, a in enumerate(packer.arrays)}
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, entry=np.frombuffer(document, np.uint8), **arrays)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _read_entry(path: Path) -> dict:
    """The entry :func:`_write_entry` wrote (no pickle is ever loaded: ``allow_pickle=False``)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    entry = _decode(json.loads(arrays.pop("entry").tobytes().decode()), arrays)
    if not isinstance(entry, dict):
        raise ValueError("not a part cache entry")
    return entry


def task_parts(data, mode: str = "grabcut", config: PartConfig | None = None,
               environment: bool = True, progress: bool = False, cache: bool = True,
               directory: str | os.PathLike | None = None,
               workers: int | None = None) -> TaskParts:
    """:func:`extract_task_parts`, read from the cache (``directory``, default
    :func:`cache_dir`) when it holds this extraction, computed and stored otherwise
    (``workers``: see :func:`extract_task_parts`)."""
    config = config or PartConfig()
    if not cache:
        return extract_task_parts(data, mode, config, environment, progress, workers)
    path = Path(directory or cache_dir()) / f"{data.task}-{mode}-" \
        f"{cache_key(data, mode, config, environment)[:32]}.npz"
    if path.is_file():
        try:
            entry = _read_entry(path)
            if entry.get("format") == FORMAT:
                log.info("parts of %s from the cache (%s)", data.task, path)
                _warn_without_parts(data, entry["report"])
                return TaskParts(entry["matched"], entry["report"], entry["seconds"], True)
        except Exception as err:  # a truncated or stale entry: recompute
            log.warning("ignoring the unreadable part cache entry %s (%s)", path, err)
    result = extract_task_parts(data, mode, config, environment, progress, workers)
    entry = {"format": FORMAT, "task": data.task, "matched": result.matched,
             "report": result.report, "seconds": result.seconds}
    try:
        _write_entry(path, entry)
    except (OSError, TypeError) as err:  # a read-only or full disk costs speed, not results
        log.warning("could not cache the parts of %s in %s (%s)", data.task, path.parent, err)
    return result

"""The part extraction's progress bar moves with the work when the demos run in worker
processes (perception.task_parts.extract_task_parts)."""

from __future__ import annotations

import time

import pytest
import tqdm

from skillprior.data import read_task
from skillprior.perception.task_parts import extract_task_parts


@pytest.mark.filterwarnings("ignore:.*never interacts")
def test_the_progress_bar_moves_as_worker_demos_finish(monkeypatch, rendered_task):
    # with worker processes the bar was handed a list gathered after every demo had finished,
    # so it sat at 0 for the whole extraction and then jumped to the end (the main job's
    # "parts cut: 15/15 [00:00, 108660 it/s]")
    stamps = []

    class Recorder:  # stands in for tqdm: when the bar starts and when each demo reaches it
        def __init__(self, iterable, **kwargs):
            self.iterable = iterable

        def __iter__(self):
            stamps.append(time.perf_counter())
            for item in self.iterable:
                stamps.append(time.perf_counter())
                yield item

    # rendered demos (a few tenths of a second each), so that the extraction times dwarf the
    # scheduler's jitter on a loaded machine (fake demos took 10 ms: a paused parent could
    # collect all four at once)
    data = read_task(rendered_task("place", seed=0, n_per_set=2))  # six demos
    monkeypatch.setattr(tqdm, "tqdm", Recorder)
    result = extract_task_parts(data, workers=2, progress=True)
    assert len(stamps) == 1 + 6 and len(result.matched) == 6
    shortest = min(result.seconds)
    # the last four demos start only when a worker comes free, so the last reaches the bar at
    # least two more extractions after the first (when the bar was handed a finished list, all
    # arrived within microseconds); when the first arrives depends on how long the submissions
    # took (a worker may start before the bar does), so it is not asserted
    assert stamps[-1] - stamps[1] >= 0.5 * shortest, (stamps, result.seconds)

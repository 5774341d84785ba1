"""The part extraction's progress bar moves with the work when the demos run in worker
processes (perception.task_parts.extract_task_parts)."""

from __future__ import annotations

import time

import pytest
import tqdm

from skillprior.perception.task_parts import extract_task_parts
from skillprior.sim import fake


@pytest.mark.filterwarnings("ignore:.*never interacts")
def test_the_progress_bar_moves_as_worker_demos_finish(monkeypatch):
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

    monkeypatch.setattr(tqdm, "tqdm", Recorder)
    data = fake.fake_task("place", n_per_set=4, n_sets=1)
    result = extract_task_parts(data, workers=2, progress=True)
    assert len(stamps) == 1 + 4 and len(result.matched) == 4
    shortest = min(result.seconds)
    # the last two demos start only when a worker comes free, so they reach the bar at least
    # one more extraction after the first (when the bar was handed a finished list, all four
    # arrived within microseconds); when the first arrives depends on how long the submissions
    # took (a worker may start before the bar does), so it is not asserted
    assert stamps[-1] - stamps[1] >= 0.5 * shortest, (stamps, result.seconds)

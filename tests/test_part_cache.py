"""The on-disk cache of a task's extracted parts (skillprior.perception.task_parts)."""

from dataclasses import replace

import numpy as np
import pytest

from skillprior.perception import PartConfig
from skillprior.perception.task_parts import cache_dir, cache_key, task_parts
from skillprior.sim import fake


@pytest.fixture(scope="module")
def data():
    return fake.fake_task("place", n_per_set=2, n_sets=1)


def _labels(parts):
    return [{k: np.asarray(p.labels) for k, p in demo.items()} for demo in parts.matched]


def test_second_call_reads_the_cache_and_gives_the_same_parts(data, tmp_path):
    first = task_parts(data, directory=tmp_path)
    assert not first.cached and len(list(tmp_path.glob("*.npz"))) == 1
    second = task_parts(data, directory=tmp_path)
    assert second.cached
    for a, b in zip(_labels(first), _labels(second), strict=True):
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
    assert second.report.frac_mode == first.report.frac_mode


def test_cache_false_neither_reads_nor_writes(data, tmp_path):
    out = task_parts(data, mode="oracle", cache=False, directory=tmp_path)
    assert not out.cached and not list(tmp_path.iterdir())


def test_key_changes_with_config_mode_environment_and_data(data):
    cfg = PartConfig()
    key = cache_key(data, "grabcut", cfg, True)
    assert key == cache_key(data, "grabcut", PartConfig(), True)
    assert key != cache_key(data, "oracle", cfg, True)
    assert key != cache_key(data, "grabcut", cfg, False)
    changed = [f for f in cfg.__dataclass_fields__
               if isinstance(getattr(cfg, f), float)][:1]
    assert changed, "PartConfig has no float field to vary"
    assert key != cache_key(data, "grabcut",
                            replace(cfg, **{changed[0]: getattr(cfg, changed[0]) * 1.5}), True)
    moved = replace(data, demos=list(data.demos))
    track = moved.demos[0].objects["o1"]
    pose = track.pose.copy()
    pose[-1, 0] += 1e-3
    moved.demos[0] = replace(moved.demos[0],
                             objects={**moved.demos[0].objects, "o1": replace(track, pose=pose)})
    assert key != cache_key(moved, "grabcut", cfg, True)


def test_an_unreadable_entry_is_recomputed_and_replaced(data, tmp_path):
    task_parts(data, mode="oracle", directory=tmp_path)
    (entry,) = tmp_path.glob("*.npz")
    entry.write_bytes(b"truncated")
    again = task_parts(data, mode="oracle", directory=tmp_path)
    assert not again.cached
    assert task_parts(data, mode="oracle", directory=tmp_path).cached


def test_default_directory_follows_the_environment_variable(monkeypatch, tmp_path):
    monkeypatch.setenv("SKILLPRIOR_CACHE_DIR", str(tmp_path))
    assert cache_dir() == tmp_path / "parts"


def test_an_object_without_parts_is_reported_once_per_task(data, tmp_path):
    import warnings

    from skillprior.perception import PerceptionWarning

    for cache in (False, True, True):  # computed, computed and stored, read from the cache
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            parts = task_parts(data, cache=cache, directory=tmp_path)
        without = {k for _, k in parts.report.without_parts}
        assert without, "the fake place task has a distractor that never interacts"
        messages = [str(w.message) for w in caught if issubclass(w.category, PerceptionWarning)]
        assert len(messages) == len(without)
        n = sum(1 for _, k in parts.report.without_parts if k == sorted(without)[0])
        assert f"{sorted(without)[0]} never interacts" in messages[0]
        assert f"in {n} of {len(data.demos)} demos" in messages[0]
    assert parts.cached


def _same(a, b, where="entry") -> None:
    """``a`` and ``b`` equal all the way down (arrays exactly, with their dtypes; the same
    types: a tuple stays a tuple, a numpy scalar a numpy scalar)."""
    import dataclasses

    assert type(a) is type(b), (where, type(a), type(b))
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            _same(a[k], b[k], f"{where}[{k!r}]")
    else:
        assert a == b or (a != a and b != b), (where, a, b)  # NaN equals NaN here


def test_a_cached_entry_is_the_computed_result(data, tmp_path):
    first = task_parts(data, directory=tmp_path)
    second = task_parts(data, directory=tmp_path)
    assert second.cached
    _same(first.matched, second.matched, "matched")
    _same(first.report, second.report, "report")
    _same(first.seconds, second.seconds, "seconds")


def test_a_pickle_planted_in_the_cache_is_never_loaded(data, tmp_path):
    """A shared cache folder cannot be made to run code: a pickle at an entry's path (raw, or
    as an object array inside an .npz) is not unpickled, and the parts are recomputed."""
    import pickle

    marker = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return exec, (f"open({str(marker)!r}, 'w').write('code ran')",)

    task_parts(data, mode="oracle", directory=tmp_path)
    (entry,) = tmp_path.glob("*.npz")
    for planted in ("raw", "npz"):
        if planted == "raw":
            entry.write_bytes(pickle.dumps({"format": 2, "task": data.task, "x": Payload()}))
        else:
            with entry.open("wb") as f:
                np.savez(f, entry=np.array([Payload()], dtype=object))
        again = task_parts(data, mode="oracle", directory=tmp_path)
        assert not again.cached and not marker.exists(), planted
        assert task_parts(data, mode="oracle", directory=tmp_path).cached  # replaced

"""conf/paths: one place for where the apps read and write, the part cache included."""

from pathlib import Path

from hydra import compose, initialize_config_dir

from skillprior.perception.task_parts import CACHE_ENV, cache_dir
from skillprior.runs.paths import use_cache_dir

CONF = Path(__file__).resolve().parents[1] / "conf"


def _compose(name: str, *overrides: str):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name=name, overrides=list(overrides))


def test_the_apps_read_their_data_dir_from_paths(monkeypatch):
    for app in ("experiment", "train", "pipeline", "generate"):
        assert _compose(app).data_dir == "outputs/data"
        assert _compose(app, "paths.data=/elsewhere").data_dir == "/elsewhere"
        assert _compose(app, "data_dir=/mine").data_dir == "/mine"  # the app's own key wins


def test_the_part_cache_follows_paths_cache(monkeypatch, tmp_path):
    monkeypatch.delenv(CACHE_ENV, raising=False)
    cfg = _compose("experiment", f"paths.cache={tmp_path / 'c'}")
    assert use_cache_dir(cfg) == tmp_path / "c"
    assert cache_dir() == tmp_path / "c" / "parts"
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "env"))  # the default reads the variable
    cfg = _compose("experiment")
    assert use_cache_dir(cfg) == tmp_path / "env" and cache_dir() == tmp_path / "env" / "parts"
    monkeypatch.delenv(CACHE_ENV)
    cfg = _compose("experiment")
    assert use_cache_dir(cfg) == Path.home() / ".cache" / "skillprior"
    assert use_cache_dir({"data_dir": "x"}) is None

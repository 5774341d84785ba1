"""Every app's config composes without Hydra warnings (a new user's console stays clean)."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

CONF = Path(__file__).resolve().parents[1] / "conf"
APPS = ("synthetic", "generate", "evaluate", "train", "experiment", "pipeline")


@pytest.mark.parametrize("name", APPS)
def test_app_config_composes_without_warnings(name):
    # conf/hydra/launcher/basic.yaml shadowed Hydra's own `basic` launcher schema, so every app
    # (synthetic, generate and evaluate unfiltered) printed the "validated against ConfigStore
    # schema" deprecation warning twice; Hydra's own config is the same launcher.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            cfg = compose(name, return_hydra_config=True)
    assert cfg.hydra.launcher._target_.endswith("BasicLauncher")
    assert [str(w.message) for w in caught] == []

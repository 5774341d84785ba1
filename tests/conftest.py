"""Session-wide test settings."""

import pytest


@pytest.fixture(autouse=True, scope="session")
def _part_cache_in_tmp(tmp_path_factory):
    """Part extractions are cached under a temporary directory, not the user's ~/.cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv("SKILLPRIOR_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()

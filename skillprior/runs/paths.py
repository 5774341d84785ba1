"""The config's ``paths`` group applied where a stage reads the environment: the part cache."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path


def use_cache_dir(cfg: Mapping) -> Path | None:
    """Point the part cache (:func:`skillprior.perception.task_parts.cache_dir`, which reads
    ``$SKILLPRIOR_CACHE_DIR``) at ``cfg.paths.cache`` for this process and the workers it starts;
    returns that directory, or None when the config has no ``paths.cache``."""
    from skillprior.perception.task_parts import CACHE_ENV

    cache = (cfg.get("paths") or {}).get("cache")
    if not cache:
        return None
    directory = Path(str(cache)).expanduser()
    os.environ[CACHE_ENV] = str(directory)
    return directory

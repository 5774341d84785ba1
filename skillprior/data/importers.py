"""The importers of recorded demonstrations, by source format, behind one call.

    summary = import_demos("robomimic", src="demos.hdf5", out="push_box.h5",
                           options={"mapping": "mapping.yaml"})

:data:`IMPORTERS` maps a format name to a function ``(src, out, options, progress) -> summary``
that reads ``src``, writes the task file ``out`` atomically (nothing on any error) and returns a
JSON-ready summary of what it read and wrote; ``options`` are the format's own settings (for
robomimic: ``mapping``, the key mapping's YAML file, :mod:`skillprior.data.robomimic`). A new
source format is one more entry here.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping

from skillprior.data.robomimic import import_robomimic

__all__ = ["IMPORTERS", "import_demos"]


def _robomimic(src, out, options: Mapping, progress: bool) -> dict:
    unknown = [k for k in options if k != "mapping"]
    if unknown or options.get("mapping") is None:
        raise ValueError(f"format=robomimic takes one option, mapping=<yaml file> (the keys that "
                         f"hold the hand, objects, time and segments); got {dict(options)}")
    return import_robomimic(src, options["mapping"], out, progress=progress)


IMPORTERS: dict[str, Callable[..., dict]] = {"robomimic": _robomimic}


def import_demos(format: str, src: str | os.PathLike, out: str | os.PathLike,
                 options: Mapping | None = None, progress: bool = False,
                 importers: Mapping[str, Callable[..., dict]] | None = None) -> dict:
    """Import ``src`` (of ``format``, one of ``importers``, default :data:`IMPORTERS`) into the
    task file ``out``. A format whose import needs more than the data package (recorded depth
    frames need perception: ``skillprior.perception.recorded.import_frames``) is passed in
    ``importers`` by its caller."""
    importers = IMPORTERS if importers is None else importers
    if format not in importers:
        raise ValueError(f"format={format!r}: the importable formats are {sorted(importers)}")
    summary = importers[format](src, out, dict(options or {}), progress)
    return {**summary, "format": format}

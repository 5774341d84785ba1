"""Import recorded demonstrations into a task file, as a Hydra app (``conf/import.yaml``).

    python -m skillprior.apps.import_demos src=demos.hdf5 format=robomimic \
        mapping=mapping.yaml out=outputs/data/push_box.h5
    python -m skillprior.apps.import_demos src=recordings/place format=frames \
        out=outputs/data/place_recorded.h5

What it does is :func:`skillprior.data.importers.import_demos` (a progress bar over the demos),
with the recorded depth frames' importer (:func:`skillprior.perception.recorded.import_frames`,
the truth-free perception) beside the data package's;
it prints what was read and written, then the summary as one JSON line, last. Relative paths
are the caller's working directory's (not Hydra's run directory).
"""

from __future__ import annotations

import json

import hydra
from hydra.utils import to_absolute_path
from omegaconf import DictConfig

from skillprior.data.importers import IMPORTERS, import_demos
from skillprior.perception.recorded import import_frames

FORMATS = {**IMPORTERS, "frames": import_frames}


@hydra.main(config_path="pkg://skillprior.conf", config_name="import", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    """The Hydra entry point (``conf/import.yaml``)."""
    options = {} if cfg.get("mapping") is None else {"mapping": to_absolute_path(cfg.mapping)}
    if cfg.get("task_name") is not None:
        options["task"] = str(cfg.task_name)
    summary = import_demos(str(cfg.format), to_absolute_path(cfg.src), to_absolute_path(cfg.out),
                           options, progress=bool(cfg.progress), importers=FORMATS)
    print(f"read {summary['demos']} demos ({summary['samples']} samples) of task "
          f"{summary['task']!r} from {summary['source']}; wrote {summary['out']}", flush=True)
    print(json.dumps(summary, allow_nan=False), flush=True)
    return summary


if __name__ == "__main__":
    main()

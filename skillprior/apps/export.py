"""Export a task file to the field's formats: robomimic (HDF5) or LeRobot v3.0 (parquet).

    python -m skillprior.apps.export data=outputs/data/cut.h5 format=robomimic out=cut.hdf5
    python -m skillprior.apps.export data=outputs/data/cut.h5 format=lerobot out=cut_lerobot
    python -m skillprior.apps.export data=cut.h5 format=lerobot out=cut_lerobot overwrite=true

A Hydra app (``conf/export.yaml``; its log under ``outputs/export/``); the work is
:func:`skillprior.data.export.export_task`'s (atomic: nothing half-written under ``out``). Bad
input (a missing file, one that is not a task file, an unknown format, an existing ``out``
without ``overwrite=true``, a missing optional package) ends with one line naming it.
"""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig

from skillprior.data import DatasetError
from skillprior.data.export import export_task


@hydra.main(config_path="pkg://skillprior.conf", config_name="export", version_base="1.3")
def main(cfg: DictConfig) -> None:
    """The Hydra entry point (``conf/export.yaml``)."""
    try:
        summary = export_task(str(cfg.data), str(cfg.format), str(cfg.out),
                              overwrite=bool(cfg.overwrite), points=int(cfg.points),
                              seed=int(cfg.seed), valid_share=float(cfg.valid_share),
                              progress=bool(cfg.progress))
    except (DatasetError, FileExistsError, ImportError, ValueError) as err:
        print(f"skillprior-export: error: {err}", file=sys.stderr)
        sys.exit(2)
    print(*summary.lines(), sep="\n")


if __name__ == "__main__":
    main()

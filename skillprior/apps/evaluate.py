"""Evaluate part extraction on task files against the ground-truth affordance parts.

    python -m skillprior.apps.evaluate data=outputs/data/place.h5
    python -m skillprior.apps.evaluate data=outputs/data            # every task file there
    python -m skillprior.apps.evaluate data=... mode=oracle         # the ground truth itself

A Hydra app (``conf/evaluate.yaml``; run directory under ``outputs/evaluate/``): what it does
is :func:`skillprior.perception.evaluate.evaluate`; it prints the summary as one JSON line, last.
"""

from __future__ import annotations

import json

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from skillprior.perception.evaluate import evaluate
from skillprior.runs.paths import use_cache_dir


@hydra.main(config_path="pkg://skillprior.conf", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    """The Hydra entry point (``conf/evaluate.yaml``)."""
    use_cache_dir(cfg)
    perception = cfg.get("perception") or {}
    summary = evaluate(cfg.data, HydraConfig.get().runtime.output_dir, mode=cfg.mode,
                       environment=bool(cfg.get("environment", True)),
                       cache=bool(cfg.get("cache", True)),
                       inputs=str(perception.get("inputs", "single_view_tracked")),
                       frame_pngs=bool(perception.get("frame_pngs", True)))
    print(json.dumps(summary, allow_nan=False))


if __name__ == "__main__":
    main()

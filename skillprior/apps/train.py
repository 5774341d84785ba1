"""Learn a task's skills from its demonstrations, as a Hydra app (``conf/train.yaml``); the logic
is in :mod:`skillprior.learn.training`.

    python -m skillprior.apps.train task=pour prior=meta seed=3
    python -m skillprior.apps.train -m prior=meta,uniform seed='range(10)'
    python -m skillprior.apps.train data=push_box.h5 prior=uniform prior.c=0.2   # any task file

Writes ``<run dir>/<skill>/skill.pt`` per skill (``skillprior.load_skill``), the same skill as
a plain torch program ``<run dir>/<skill>/skill.pt2`` (``torch.export.load``; no skillprior
needed: :func:`skillprior.skill.export.export_plan`, with ``load_skill.py`` and
``skill_features.py`` beside it) and metrics.json;
the last stdout line is one JSON object: the summary per prior, ``skills`` (skill → skill.pt),
``experiment`` ("train"), ``run_dir`` and ``skipped``.
"""

import re
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf

from skillprior.experiments.runner import last_line, run_train
from skillprior.runs.task_configs import command


def train_name(task: str, data: str | None = None) -> str:
    """The run directory's name: the task file's name with ``data=<file>``, else the ``task=``
    choice; characters other than letters, digits, ``.``, ``_`` and ``-`` (the ``:`` of
    ``task=module:Class``) become ``_``, so the folder is valid on every file system."""
    return re.sub(r"[^\w.-]", "_", Path(data).stem if data else task)


OmegaConf.register_new_resolver("skillprior.train_name", train_name, replace=True)


@hydra.main(config_path="pkg://skillprior.conf", config_name="train", version_base="1.3")
def _app(cfg) -> dict:
    run_dir = HydraConfig.get().runtime.output_dir
    metrics, skipped = run_train(cfg, run_dir)
    print(last_line(metrics, run_dir, skipped), flush=True)
    return metrics["summary"]


main = command(_app)


if __name__ == "__main__":
    main()

"""The paper's benchmarks as a Hydra app (``conf/experiment.yaml``); the logic is in
:mod:`skillprior.experiments`.

    python -m skillprior.apps.experiment experiment=feature_selection        # Figs. 8–10
    python -m skillprior.apps.experiment experiment=goal_prediction          # Fig. 11
    python -m skillprior.apps.experiment experiment=curriculum
    python -m skillprior.apps.experiment experiment=execution                # Sec. V-D (SAPIEN)
    python -m skillprior.apps.experiment -m seed='range(10)' hydra/launcher=joblib sweep_id=fig8

The last stdout line is one JSON object: the summary per prior (fractions; goal prediction:
``rmse_cm``; execution: ``{"success": {"overall", <skill>: rate}, ...}``), plus ``experiment``,
``run_dir`` and ``skipped``.
"""

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf

from skillprior.experiments.registry import help_lines
from skillprior.experiments.runner import last_line, run_experiment
from skillprior.runs.task_configs import command

# --help's list of the experiments (conf/hydra/help/experiment.yaml)
OmegaConf.register_new_resolver("skillprior.experiments", help_lines, replace=True)


@hydra.main(config_path="pkg://skillprior.conf", config_name="experiment", version_base="1.3")
def _app(cfg) -> dict:
    run_dir = HydraConfig.get().runtime.output_dir
    metrics, skipped = run_experiment(cfg, run_dir)
    print(last_line(metrics, run_dir, skipped), flush=True)
    return metrics["summary"]


main = command(_app)


if __name__ == "__main__":
    main()

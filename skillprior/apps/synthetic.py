"""The learning core on a built-in synthetic problem, as a Hydra app (``conf/synthetic.yaml``);
the problem is in :mod:`skillprior.learn.synthetic`.

    python -m skillprior.apps.synthetic
    python -m skillprior.apps.synthetic seed=3 n_demos=8

Prints the selected features per component (true, meta prior, uniform prior); the last stdout
line is one JSON object: ``meta`` and ``uniform`` (precision, recall, accuracy) and
``skill_path`` (the meta-prior skill, ``<run dir>/skill.pt``).
"""

import json

import hydra
from hydra.core.hydra_config import HydraConfig

from skillprior.learn.synthetic import run


@hydra.main(config_path="pkg://skillprior.conf", config_name="synthetic", version_base="1.3")
def main(cfg) -> None:
    out_dir = HydraConfig.get().runtime.output_dir
    metrics = run(seed=cfg.seed, n_demos=cfg.n_demos, n_earlier=cfg.n_earlier,
                  kernel=cfg.ssvs.kernel, num_samples=cfg.ssvs.num_samples,
                  warmup=cfg.ssvs.warmup, num_chains=cfg.ssvs.num_chains, out_dir=out_dir,
                  scaling=cfg.ssvs.get("scaling"), calibration=cfg.calibration)
    print(json.dumps({k: metrics[k] for k in ("meta", "uniform", "skill_path")}))


if __name__ == "__main__":
    main()

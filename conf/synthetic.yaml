# The learning core on a built-in synthetic problem (python -m skillprior.apps.synthetic).
defaults:
  - paths: default
  - hydra: default
  - _self_

seed: 0
n_demos: 5        # N demonstrations of the new skill (and of each earlier skill)
n_earlier: 8      # earlier skills the meta prior is trained on
calibration: base_rate  # the meta prior: base_rate, calibrated to the earlier skills' relevant
                        # fraction (the default for a new skill) | none: the paper's
ssvs:
  kernel: collapsed   # collapsed | paper
  num_samples: 1000
  warmup: 200
  num_chains: 4
  scaling: physical   # select_features' scaling of Φ and W̃ (conf/ssvs/collapsed.yaml)

hydra:
  run:
    dir: ${paths.outputs}/synthetic/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: ${paths.outputs}/multirun/synthetic/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}

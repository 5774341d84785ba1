# Hydra's settings of the apps whose sweeps run experiments side by side (experiment, train):
# the shared ones plus the per-job thread budget (skillprior.runs.threads).
defaults:
  - default
callbacks:
  threads:
    _target_: skillprior.runs.threads.ThreadBudget

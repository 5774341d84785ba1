# @package _global_
# Why the meta prior over-selects: the feature-selection benchmark's own trials, the
# meta prior alone against SSVS by feature group (skillprior.experiments.diagnose_meta).
# Needs the benchmark's two priors; metrics.json holds the analyses, diagnose_meta.png the plot.
defaults:
  - /prior@priors.meta: meta_paper       # the paper's (calibration: none), diagnosed
  - /prior@priors.uniform: uniform

experiment:
  name: diagnose_meta
  skills: null          # null: every skill of task.tasks; or e.g. [pour, place]
  n_demos: 5
  repetitions: 10
  compare_trials: null  # a stored feature_selection run's trials.csv: are the selections its?
  plot: true            # diagnose_meta.png in the run directory

# @package _global_
# Paper Sec. V-B, Figs. 8–10: meta vs uniform prior for SSVS feature selection, 9 skills × 10
# repetitions, N = 5 demos, scored against the ground-truth relevance (3 components pooled).
# Paper: meta precision 48.9 %, recall 64.9 %, accuracy 89.2 %; uniform 18.4 %, 5.7 %.
# meta is the paper's prior; meta_calibrated (beyond the paper) the calibrated one users get.
defaults:
  - /prior@priors.meta: meta_paper       # the paper's (calibration: none)
  - /prior@priors.uniform: uniform
  - /prior@priors.meta_calibrated: meta   # beyond the paper: the calibrated meta prior

experiment:
  name: feature_selection
  skills: null         # null: every skill of task.tasks; or e.g. [pour, place]
  n_demos: 5
  repetitions: 10
  zero_division: 0.0   # precision when nothing is selected (nan: undefined, left out of means)

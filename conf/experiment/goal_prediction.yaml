# @package _global_
# Paper Sec. V-C, Fig. 11: goal RMSE (cm) of a held-out demo from N = 5 others, with the rule's
# features, the meta prior's and the uniform prior's selections, and all features.
# Paper: 4.33, 6.34, 9.86, 11.9 cm.
defaults:
  - /prior@priors.ground_truth: ground_truth
  - /prior@priors.meta: meta_paper       # the paper's (calibration: none)
  - /prior@priors.uniform: uniform
  - /prior@priors.all: all
  - /prior@priors.meta_calibrated: meta   # beyond the paper: the calibrated meta prior

experiment:
  name: goal_prediction
  skills: null
  n_train: 5
  repetitions: 10
  # The regression of every method (skillprior.learn.regression.regress); 0 and null give
  # the plain least squares that select_features ends with:
  min_feature_std: 0.001   # m: features varying less across the 5 training demos are left out
  pinv_rtol: 0.01          # singular values of the standardised design below 1 % are dropped
  # Features of a part the extraction did not find in a demo (filled in by the part matching):
  # as_filled (the paper) | impute = the mean of the feature's observed training values
  unobserved_features: as_filled
  # null (the paper) | f >= 0: the test demo's features clipped to f ranges beyond the training
  # demos' [min, max] (0: no extrapolation)
  clip_features: null

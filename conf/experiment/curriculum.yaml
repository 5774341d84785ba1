# @package _global_
# Beyond the paper: skills learned one after another; each learned skill's SELECTED features
# (as labels) join the meta prior's pool. Recall and precision vs the number of earlier skills.
defaults:
  - /prior@priors.meta: meta             # the calibrated meta prior (users' default)

experiment:
  name: curriculum
  skills: null         # the skills to learn (null: all of task.tasks)
  order: null          # a fixed order (list of skills); null: a random order per repetition
  shuffle: true        # false: the task files' order
  labels: selected     # selected | ground_truth (an oracle teacher for every skill)
  n_teacher: 1         # the first skills of the order are labelled by the teacher (ground truth)
  initial_c: 0.0997    # uniform prior while the pool has no positive (paper: 9.97 % relevant)
  n_demos: 5
  repetitions: 10

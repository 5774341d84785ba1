# @package _global_
# Paper Sec. V-D: every skill of task.tasks, learned with the meta prior from ALL the task's
# demonstrations (paper: N = 15), executed in new SAPIEN scenes — new object combinations
# (drawn slot by slot across the task's object sets), new layouts and grasps (seeds no demo
# used) — 3 times each; a failed prep skill counts as failed and the skill after it starts from
# the teacher's prep state. Success per skill and overall (paper: 77.8 % on the real PR2).
#   python -m skillprior.apps.experiment experiment=execution
#   python -m skillprior.apps.experiment experiment=execution task=place experiment.executions=1
#   python -m skillprior.apps.experiment experiment=execution parts=extracted seed=3
# The priors (meta: the paper's; uniform; meta_calibrated: the calibrated meta prior, as users
# train skills, docs/decisions.md) and the controls (ground_truth: the task's rules as skills;
# sabotaged: the same with the goal displaced 5 cm along the task frame's x) run on the same
# scenes (paired) (skillprior.experiments.execution). The run directory gets metrics.json,
# trials.csv (one row per skill execution), summary.json, skills/<prior>/<skill>/skill.pt, png/.
defaults:
  - /prior@priors.meta: meta_paper       # the paper's (calibration: none)
  - /prior@priors.uniform: uniform
  - /prior@priors.meta_calibrated: meta   # beyond the paper: the calibrated meta prior

experiment:
  name: execution
  executions: 3            # per skill (paper: 3)
  n_demos: null            # null: all demos of each task file (paper: 15)
  priors: null             # null: every entry of priors (the first one is the summary's)
  skill_dir: null          # execute saved skills (<skill_dir>/<skill>/skill.pt) instead of training
  controls: [ground_truth, sabotaged]  # executed beside the priors ([]: none)
  sabotage_offset: [0.05, 0.0, 0.0]    # m, the sabotaged control's goal displacement (task frame)
  sabotage_directions: false  # true: also the rules with the goal displaced 5 cm along each of the
                               #   task frame's +-x, +-y, +-z (skillprior.experiments.sabotage):
                               #   summary's sabotage_directions, sabotage_directions.md
  pool_tasks: ${pool_tasks}  # the meta prior's pool (own task left out): conf/experiment.yaml's
  pool_dir: ${pool_dir}      # null: data_dir
  # the skill's regression on the selected features (as conf/train.yaml)
  min_feature_std: 0.001
  pinv_rtol: 0.01
  # execution (skillprior.experiments.execution.ExecutionConfig)
  new_combinations: true   # only object combinations no demo showed
  clouds: kinect           # kinect: the head Kinect's fused model (as the demos) | mesh: samples
  orientation: demos       # demos: their mean orientation path | task: the teacher's schedule
  settle: 2.0              # the DMP runs 2 × the demos' mean duration (phase e^-8: at rest)
  position_tol: 0.001      # m: an IK target missed by more fails the skill
  orientation_tol: 0.01    # rad
  max_joint_step: 0.15     # rad between samples: more is a joint jump (failed)
  collisions: fail         # fail | report: objects that may not touch overlapping, or one
  table_tol: 0.01          #   more than this (m) into the table, fail the skill
  max_attempts: 30         # scenes drawn per execution until the teacher solves one
  png: true                # the priors' executions: png/<task>_e<i>_<prior>.png (final frame),
                           #   png/<task>_e<i>_<prep>_<prior>.png
  png_executions: null     # null: pictures of every execution | k: of the first k per task only
  workers: null            # processes the scenes run in (one thread each; the same results as 1):
                           #   null: the job's cores (skillprior.experiments.scene_pool)

# @package _global_
# Beyond the paper: self-improvement by policy search. Each skill of task.tasks is learned with
# the meta prior from all its task's demos (as experiment=execution), then refined in task
# order by CMA-ES over its goal biases (or its selected goal weights and biases) with
# skillprior.skill.policy_search, rewarded in new SAPIEN scenes by its check (2 x success plus the mean signed
# distance of the check's numbers to their success bands), kept only if it is not worse than
# the start on the search's own scenes (the acceptance rule), and evaluated before / after on
# the execution experiment's held-out scenes (skillprior.experiments.refinement).
#   python -m skillprior.apps.experiment experiment=refinement task=tilt
#   python -m skillprior.apps.experiment experiment=refinement experiment.refinement.coordinates=selected
# The last stdout line: {"before": {...}, "after": {...}, "executions": <search executions>,
# ...}. The run directory gets metrics.json (per skill: the search's history), trials.csv (the
# evaluation's rows), summary.json and skills/{meta,refined}/<skill>/skill.pt.
defaults:
  - /prior@priors.meta: meta_paper       # the paper's (calibration: none)
  - /prior@priors.meta_calibrated: meta   # beyond the paper: the calibrated meta prior

experiment:
  name: refinement
  prior: meta              # the entry of priors the skills are learned with (one per run;
                           #   experiment.prior=meta_calibrated: the calibrated meta prior)
  n_demos: null            # null: every demo of each task file (paper: 15)
  pool_tasks: ${pool_tasks}
  pool_dir: ${pool_dir}
  min_feature_std: 0.001   # the regression, as experiment=execution
  pinv_rtol: 0.01
  refinement:              # skillprior.experiments.refinement.RefinementConfig
    population: 8          # CMA-ES candidates per generation
    generations: 4         # per skill: 32 search + 8 acceptance executions
    scenes_per_generation: 1   # every candidate of a generation runs in the same new scene(s)
    evaluations: 6         # held-out scenes per task, before and after (paired)
    step: 0.01             # m: one sigma moves each goal component by 1 cm at the demos' features
    length_unit: 0.01      # m: the reward's distance unit for lengths
    angle_unit_deg: 10.0   # its unit for angles
    scope: task            # task: a prep skill is scored with the skills after it | skill: alone
    validation: 0          # 0: accept on the search's own scenes | n: on n fresh scenes
    coordinates: bias      # bias: the goal's 3 constants | selected: + the selected features' goal weights
  # execution (skillprior.sim.execute.executor.ExecutionConfig), as experiment=execution
  new_combinations: true
  clouds: kinect
  orientation: demos
  settle: 2.0
  position_tol: 0.001
  orientation_tol: 0.01
  max_joint_step: 0.15
  collisions: fail
  table_tol: 0.01
  max_attempts: 30
  png: false

# Learn the skills of a task (python -m skillprior.apps.train task=pour prior=meta seed=3; a
# task of your own: task=my_lab.tasks:StackTask, docs/tasks.md; any task file: data=<file>, e.g.
# one written by skillprior-import):
# every skill of task.tasks is learned from n_demos of its demonstrations with the chosen prior
# (meta: calibrated, the default | meta_paper: the paper's | uniform | ground_truth | all) and saved as <run dir>/<skill>/skill.pt
# (skillprior.load_skill). The meta prior / uniform c learn from the ground-truth relevance of
# the OTHER tasks in pool_tasks (files <pool_dir>/<task>.h5). Sweep with -m, e.g.
#   python -m skillprior.apps.train -m prior=meta,uniform seed='range(10)'
defaults:
  - paths: default
  - hydra: sweeps
  - task: pour
  - prior: meta
  - ssvs: collapsed
  - _self_

data: null               # a task file to train instead of task= (e.g. one imported by
                         # skillprior-import: its task and skills are the file's own)
seed: 0
parts: oracle            # oracle: ground-truth parts | extracted: skillprior.perception (hook)
data_dir: ${paths.data}
n_demos: null            # null: all demos of the task file (paper Sec. V-D: 15); else a subset
pool_tasks: [place, push, tilt, cut, pour, wipe]   # the task being trained is left out
pool_dir: ${data_dir}
# The skill's regression on the selected features (skillprior.learn.regression.regress); 0 and
# null give the plain least squares that select_features ends with:
min_feature_std: 0.001   # m: selected features varying less across the demos are left out
pinv_rtol: 0.01          # singular values of the standardised design below 1 % are dropped
progress: true
sweep_id: ${now:%Y-%m-%d}_${now:%H-%M-%S}

hydra:
  run:
    dir: ${paths.outputs}/train/${skillprior.train_name:${hydra:runtime.choices.task},${data}}-${prior.kind}/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: ${paths.outputs}/multirun/train/${sweep_id}
    subdir: ${hydra.job.num}

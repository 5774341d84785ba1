# The paper's benchmarks (python -m skillprior.apps.experiment experiment=<name>):
#   feature_selection (Sec. V-B, Figs. 8–10), goal_prediction (Sec. V-C, Fig. 11),
#   curriculum (beyond the paper). Sweep with -m, e.g.
#   python -m skillprior.apps.experiment -m experiment=feature_selection seed='range(5)' sweep_id=fig8
# A run writes .hydra/ (config, overrides, config.resolved.yaml), metrics.json (atomic),
# summary.json and trials.csv into its run directory; an existing complete metrics.json with
# the same config is reused ("skipping ..."), so relaunching a killed sweep with the same
# sweep_id redoes only the unfinished runs. Aggregate a sweep with
#   python -m skillprior.apps.results outputs/multirun/<experiment>/<sweep_id>
defaults:
  - paths: default
  - hydra: sweeps
  - task: all
  - ssvs: collapsed
  - experiment: feature_selection
  # null: every prior of the experiment, on the same demos and scenes (paired); prior=<name>
  # (conf/prior/) runs that prior alone, e.g. -m prior=meta,uniform seed='range(10)' (the
  # aggregate pools a sweep's priors side by side)
  - prior: null
  - _self_
  - override hydra/help: experiment   # --help lists the experiments (conf/hydra/help/)

seed: 0
parts: oracle            # oracle: ground-truth parts | extracted: skillprior.perception (hook)
data_dir: ${paths.data}  # the task files <data_dir>/<task>.h5 (python -m skillprior.apps.generate)
# The meta prior's pool and the uniform prior's c: the skills of these tasks' files
# (<pool_dir>/<task>.h5) besides those of task.tasks, a skill's own task always left out (as
# train and execution). So task=<one> runs, e.g. task=push scores push_prep and push with a
# meta prior learned from the other five tasks; pool_tasks=[] pools task.tasks only. The
# curriculum pools its own earlier skills instead.
pool_tasks: [place, push, tilt, cut, pour, wipe]
pool_dir: null           # null: data_dir
progress: true           # tqdm progress bars (stderr); not part of the run's identity
sweep_id: ${now:%Y-%m-%d}_${now:%H-%M-%S}   # a -m sweep's folder; give it a name to resume

hydra:
  run:
    dir: ${paths.outputs}/${experiment.name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: ${paths.outputs}/multirun/${experiment.name}/${sweep_id}
    subdir: ${hydra.job.num}

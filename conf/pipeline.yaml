# The main job (`make run`): demonstrations → parts → feature selection and goal prediction,
# with extracted and oracle parts, at the paper's scale (python -m skillprior.apps.pipeline).
defaults:
  - paths: default
  - hydra: default
  - task: all                     # conf/task/: the scored tasks; a plug-in task with
                                  # task=<module>:<Class> (docs/tasks.md)
  - sim: default                  # conf/sim/: how the demonstrations are generated
  - _self_

seed: 0
data_dir: ${paths.data}           # the six task files; reused when valid and made with `seed`
                                  # and the sim settings, generated otherwise
parts: [extracted, oracle]
experiments: [feature_selection, goal_prediction]
overrides: []                     # extra overrides for every experiment, e.g. ["ssvs=paper"]

hydra:
  run:
    dir: ${paths.outputs}/pipeline/${now:%Y-%m-%d}/${now:%H-%M-%S}

# The main job (`make run`): demonstrations → parts → feature selection and goal prediction,
# with extracted and oracle parts, and the execution experiment (PhysX executions of every
# skill) with extracted parts, at the paper's scale (python -m skillprior.apps.pipeline).
defaults:
  - paths: default
  - hydra: default
  - task: all                     # conf/task/: the scored tasks; a plug-in task with
                                  # task=<module>:<Class> (docs/tasks.md)
  - sim: default                  # conf/sim/: how the demonstrations are generated
  - _self_

seed: 0
data_dir: ${paths.data}           # the six task files; reused when valid and made with `seed`,
                                  # the sim settings and perception_truth, generated otherwise
perception_truth: false           # the demos perceived as a real robot would (no simulator
                                  # truth); true: the simulator's truth names, frames, grasps
parts: [extracted, oracle]
experiments: [feature_selection, goal_prediction, execution]
# The execution experiment's parts: extracted, as the paper's robot executed skills learned from
# the parts it extracted; oracle doubles the stage's cost (execution_parts=[extracted,oracle]).
execution_parts: [extracted]
overrides: []                     # extra overrides for every experiment, e.g. ["ssvs=paper"]
execution_overrides: []           # and for the execution experiment only, after them,
                                  # e.g. ["experiment.executions=1", "experiment.workers=1"]

hydra:
  run:
    dir: ${paths.outputs}/pipeline/${now:%Y-%m-%d}/${now:%H-%M-%S}

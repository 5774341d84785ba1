# Part extraction evaluated against the tasks' ground-truth affordance parts
# (python -m skillprior.apps.evaluate; the metric: skillprior.perception.metrics).
# The last line printed is JSON: mean_part_iou / _precision / _recall and per_task.
defaults:
  - paths: default
  - hydra: default
  - _self_

data: ???        # a task file (.h5) or a directory of them
mode: grabcut    # grabcut | oracle | oracle_interacting (the affordance parts themselves)
perception:
  inputs: single_view_tracked   # single_view_tracked (what the head Kinect saw) | fused_true (oracle)
  frame_pngs: true              # one PNG per head-Kinect frame of each task's first demo
cache: true      # reuse extractions from $SKILLPRIOR_CACHE_DIR/parts (default ~/.cache/skillprior)

hydra:
  run:
    dir: ${paths.outputs}/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}

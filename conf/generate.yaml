# Demonstrations of the paper's six tasks, one HDF5 file per task:
#   python -m skillprior.apps.generate task=<name> seed=<s> out=<file.h5>
#   python -m skillprior.apps.generate task=all seed=<s>          # ${data_dir}/<task>.h5
# `task` is the shared config group conf/task/ (task.tasks lists the tasks to generate; each
# task.<name>.file is where the training and experiment apps read it); a task of your own:
#   python -m skillprior.apps.generate task=my_lab.tasks:StackTask     # docs/tasks.md
defaults:
  - paths: default
  - hydra: default
  - task: place
  - sim: default     # conf/sim/: demos per object set, object sets, the teacher's settings
  - _self_

seed: 0
data_dir: ${paths.data}
out: null          # a file (one task) or a directory (several); null: each task.<name>.file
png: false         # first and last frame of each set's first demo, in the run directory's png/
progress: true     # tqdm bar
perception_truth: false  # true: the simulator's truth names, frames and grasps the objects
                         # (false: as a real robot, from the URDF self filter, seeds, motion)
jobs: 1            # tasks generated at once, one process (and one thread) each; the same files

hydra:
  run:
    dir: ${paths.outputs}/generate/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: ${paths.outputs}/multirun/generate/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}

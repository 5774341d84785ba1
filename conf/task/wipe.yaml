# @package task
# The wipe task: its skills in execution order and its task file (skillprior.data.hdf5).
# `task=wipe` selects it alone (task.tasks = [wipe]); task=all composes all six.
wipe:
  skills: [wipe_prep, wipe]
  file: ${data_dir}/wipe.h5
tasks: [wipe]

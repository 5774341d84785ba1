# @package task
# The cut task: its skills in execution order and its task file (skillprior.data.hdf5).
# `task=cut` selects it alone (task.tasks = [cut]); task=all composes all six.
cut:
  skills: [cut_prep, cut]
  file: ${data_dir}/cut.h5
tasks: [cut]

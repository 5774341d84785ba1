# @package task
# The pour task: its skills in execution order and its task file (skillprior.data.hdf5).
# `task=pour` selects it alone (task.tasks = [pour]); task=all composes all six.
pour:
  skills: [pour]
  file: ${data_dir}/pour.h5
tasks: [pour]

# @package task
# The tilt task: its skills in execution order and its task file (skillprior.data.hdf5).
# `task=tilt` selects it alone (task.tasks = [tilt]); task=all composes all six.
tilt:
  skills: [tilt]
  file: ${data_dir}/tilt.h5
tasks: [tilt]

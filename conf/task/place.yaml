# @package task
# The place task: its skills in execution order and its task file (skillprior.data.hdf5).
# `task=place` selects it alone (task.tasks = [place]); task=all composes all six.
place:
  skills: [place]
  file: ${data_dir}/place.h5
tasks: [place]

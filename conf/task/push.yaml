# @package task
# The push task: its skills in execution order and its task file (skillprior.data.hdf5).
# `task=push` selects it alone (task.tasks = [push]); task=all composes all six.
push:
  skills: [push_prep, push]
  file: ${data_dir}/push.h5
tasks: [push]

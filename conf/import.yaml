# Import recorded demonstrations into a task file (python -m skillprior.apps.import_demos
# src=demos.hdf5 format=robomimic mapping=mapping.yaml out=push_box.h5, or src=recordings/place
# format=frames out=place.h5; docs/demonstrations.md, docs/truth_free_perception.md).
# The task file then feeds every command that takes one: skillprior-evaluate data=<out>,
# skillprior-train data=<out>.
defaults:
  - paths: default
  - hydra: default
  - _self_

src: ???          # the recorded demonstrations
format: robomimic # robomimic: an HDF5 file | frames: a frames folder, or a folder of them (one
                  #   demonstration each: skillprior.data.frames_folder), perceived truth-free
mapping: null     # format=robomimic: the YAML key mapping (which obs/ keys hold what)
task_name: null   # format=frames: the task's name (default: the recordings' meta.json)
out: ???          # the task file to write (atomically; nothing is written on any error)
progress: true    # a progress bar over the demos

hydra:
  run:
    dir: ${paths.outputs}/import/${now:%Y-%m-%d}/${now:%H-%M-%S}

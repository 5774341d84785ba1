# Export a task file to one of the field's formats:
#   python -m skillprior.apps.export data=outputs/data/cut.h5 format=robomimic out=cut_robomimic.h5
#   python -m skillprior.apps.export data=outputs/data/cut.h5 format=lerobot out=cut_lerobot
# robomimic: one HDF5 file; lerobot: a LeRobot v3.0 directory (needs pyarrow: skillprior[lerobot]).
defaults:
  - paths: default
  - hydra: default
  - _self_

data: ???          # the task file (HDF5) to export
format: ???        # robomimic | lerobot
out: ???           # the file (robomimic) or directory (lerobot) to write; refused if it exists
overwrite: false   # replace an existing out
points: 512        # points per object cloud (resampled to this fixed count)
seed: 0            # the resampling's seed (and robomimic's train/valid split)
valid_share: 0.1   # share of the demos in robomimic's mask/valid
progress: true     # tqdm bar over the demos

hydra:
  run:
    dir: ${paths.outputs}/export/${now:%Y-%m-%d}/${now:%H-%M-%S}

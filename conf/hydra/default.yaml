# Hydra's settings every app shares (each app's `defaults: - hydra: default`): the job runs in
# the directory it was started from (relative paths are the caller's), not in its run folder.
job:
  chdir: false

# Part extraction evaluated against the ground-truth parts (python -m skillprior.perception.evaluate).
data: ???        # a task file (.h5) or a directory of them
mode: grabcut    # grabcut | oracle | oracle_interacting
cache: true      # reuse extractions from $SKILLPRIOR_CACHE_DIR/parts (default ~/.cache/skillprior)

hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false

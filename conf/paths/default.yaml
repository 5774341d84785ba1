# Where the apps read and write, written once (each app's `defaults: - paths: default`); the
# apps' own keys point here, e.g. data_dir: ${paths.data}, so `data_dir=DIR` still overrides it.
# data and outputs lie under root: $SKILLPRIOR_ROOT where it is set (or paths.root=DIR), else
# outputs (relative to the working directory, where an installed command is started).
root: ${oc.env:SKILLPRIOR_ROOT,outputs}
data: ${paths.root}/data  # the task files <data>/<task>.h5
outputs: ${paths.root}    # run folders (<outputs>/<app>/<date>/<time>) and sweeps (<outputs>/multirun)
cache: ${oc.env:SKILLPRIOR_CACHE_DIR,'~/.cache/skillprior'}   # the part extractions (parts/)

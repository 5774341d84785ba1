# Where the apps read and write, written once (each app's `defaults: - paths: default`); the
# apps' own keys point here, e.g. data_dir: ${paths.data}, so `data_dir=DIR` still overrides it.
data: outputs/data        # the task files <data>/<task>.h5
outputs: outputs          # run folders (<outputs>/<app>/<date>/<time>) and sweeps (<outputs>/multirun)
cache: ${oc.env:SKILLPRIOR_CACHE_DIR,'~/.cache/skillprior'}   # the part extractions (parts/)

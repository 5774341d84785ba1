# Local parallel sweeps: each job in its own worker process (joblib's loky backend).
#   python -m skillprior.apps.experiment -m hydra/launcher=joblib seed='range(10)'
# All keys of hydra_plugins.hydra_joblib_launcher.config.JobLibLauncherConf are spelled out, so
# this file does not depend on Hydra's (deprecated) automatic schema matching of same-name
# configs; the entry points silence that deprecation warning.
# Each SSVS batch uses numba's parallel loops: every job runs cores // min(n_jobs, jobs in the
# sweep) threads in numba, torch and BLAS (skillprior.runs.threads), so the jobs share
# the cores instead of oversubscribing them.
_target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
n_jobs: -1                # concurrent jobs; -1: one per CPU
backend: null             # null: loky (processes)
prefer: processes
require: null
verbose: 0
timeout: null
pre_dispatch: 2*n_jobs
batch_size: auto
temp_folder: null
max_nbytes: null
mmap_mode: r

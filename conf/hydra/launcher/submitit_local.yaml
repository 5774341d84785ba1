# submitit's local executor: every job runs as its own process on this machine, with its logs
# and pickled result under <sweep dir>/.submitit/<job id>/ (the same code path as on SLURM).
#   python -m skillprior.apps.experiment -m hydra/launcher=submitit_local seed='range(4)'
# All keys of hydra_plugins.hydra_submitit_launcher.config.LocalQueueConf are spelled out (see
# joblib.yaml for why).
_target_: hydra_plugins.hydra_submitit_launcher.submitit_launcher.LocalLauncher
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
timeout_min: 60           # a feature-selection run at the paper's scale takes minutes
cpus_per_task: null       # threads per job; null: cores // jobs in the sweep (all run at once)
gpus_per_node: null
tasks_per_node: 1
mem_gb: null
nodes: 1
name: ${hydra.job.name}
stderr_to_stdout: false

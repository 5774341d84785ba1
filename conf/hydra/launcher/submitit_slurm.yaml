# SLURM through submitit: one array job per sweep, one task per run directory.
#   python -m skillprior.apps.experiment -m hydra/launcher=submitit_slurm \
#       hydra.launcher.partition=<your partition> seed='range(10)' experiment=feature_selection
# A ready configuration for the experiments (CPU only; no GPU is used anywhere):
#   partition   the cluster's CPU partition: set it (here or on the command line);
#   timeout_min the wall-time limit per run (--time), 60 min: a feature-selection or
#               goal-prediction run at the paper's scale takes a few minutes on 4 cores;
#   cpus_per_task 4 (--cpus-per-task): each job's numba, torch and BLAS threads are set to
#               SLURM_CPUS_PER_TASK (skillprior.runs.threads), so jobs sharing a node do
#               not oversubscribe it;
#   mem_gb      8 (--mem): a run needs well under 2 GB;
#   setup       shell lines run before the job, e.g. ["module load python/3.11"]; none needed
#               where the nodes see this checkout: the job runs this .venv's python by its path
#               and inherits the submitting shell's environment (sbatch --export=ALL).
# The nodes must see the checkout, the task files (data_dir) and the sweep directory (a shared
# file system), like any submitit sweep. Runs are resumable: resubmitting the same sweep (same
# sweep_id) skips the finished runs. scripts/slurm_local.sh starts a single-node SLURM on this
# machine to try it (partition "local"; tests/test_cluster.py).
# All keys of hydra_plugins.hydra_submitit_launcher.config.SlurmQueueConf are spelled out (see
# joblib.yaml for why).
_target_: hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
partition: cpu
timeout_min: 60
cpus_per_task: 4
mem_gb: 8
gpus_per_node: null
tasks_per_node: 1
nodes: 1
name: ${hydra.job.name}
stderr_to_stdout: false
qos: null
comment: null
constraint: null
exclude: null
gres: null
cpus_per_gpu: null
gpus_per_task: null
mem_per_gpu: null
mem_per_cpu: null
account: null             # --account, if the cluster bills by account
signal_delay_s: 120
max_num_timeout: 0
additional_parameters: {}
array_parallelism: 64     # runs of one sweep at the same time
setup: []

# Hydra's own launcher (the default): the jobs of a -m sweep run one after another in this
# process, each with its own run directory.
#   python -m skillprior.experiment -m hydra/launcher=basic seed='range(3)'
# For parallel jobs on this machine use joblib; for a cluster, submitit_slurm.
_target_: hydra._internal.core_plugins.basic_launcher.BasicLauncher

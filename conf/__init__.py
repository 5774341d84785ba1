"""The apps' Hydra configs, read as the package skillprior.conf (skillprior/conf links here)."""

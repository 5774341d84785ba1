# The experiment app's --help (Hydra's default help, the registered experiments first): each
# experiment's line is skillprior.experiments.registry's, through the resolver the app registers.
defaults:
  - default   # Hydra's own (its app_name and footer)
  - _self_

header: |
  ${hydra.help.app_name}: the paper's benchmarks (experiment=<name>; the last stdout line is one
  JSON object). Sweep with -m, e.g. -m experiment=feature_selection seed='range(5)' sweep_id=fig8
template: |
  ${hydra.help.header}
  == Experiments ==
  ${skillprior.experiments:}

  == Configuration groups ==
  Compose your configuration from those groups (group=option)

  $APP_CONFIG_GROUPS

  == Config ==
  Override anything in the config (foo.bar=value)

  $CONFIG

  ${hydra.help.footer}

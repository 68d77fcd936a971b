# `motorlab run --help`: Hydra's application help, with Motorlab's own options.
app_name: motorlab run
header: |-
  usage: motorlab run [-m] [Hydra flags] [-q | -v] [OVERRIDE ...]

  Run an experiment (or, with -m, a sweep). Every stage is cached in the store; what did not
  change is reused. See `motorlab --help` for the other commands and the environment variables.
footer: |-
  Exit codes: 0 success; 1 a job or stage failed; 2 usage or config error; 130 interrupted.
  Powered by Hydra (https://hydra.cc). Use --hydra-help to view Hydra's help.
template: |-
  ${hydra.help.header}

  == Options ==
  -q, --quiet           console shows warnings and errors only (the job's log file keeps everything)
  -v, --verbose         also Motorlab's debug lines
  -m, --multirun        a sweep: comma lists (learner=knn,rf), range(...), or any sweeper's grammar
                        (hydra/sweeper=optuna with interval(...), choice(...), tag(...))
  --cfg job|hydra|all   print the composed config instead of running (with --resolve, --package)
  --info [WHAT]         Hydra information: all, config, defaults, defaults-tree, plugins, searchpath
  -cd, --config-dir DIR an extra config directory (your own experiments: experiment=NAME)
  -cp DIR, -cn NAME     another primary config directory / config name
  -sc install=bash|zsh|fish   print a shell-completion script: eval "$$(motorlab run -sc install=bash)"
  --hydra-help          Hydra's own flags and help
  objective=METRIC      with a sweeper that optimises: the table metric each job returns

  == Config groups ==
  Compose your configuration from those groups (e.g. experiment=table_4_1 learner=rf)

  $APP_CONFIG_GROUPS

  == Config ==
  Override anything in the config (e.g. learner.n_neighbors=3 seed=1)

  $CONFIG

  ${hydra.help.footer}

# Independent stages run at the same time in `stages` worker processes (auto: the CPUs this
# process may use, at most 4, for a run computing at least 16 stages — smaller runs one after
# another, the workers' start-up costing more than they save; 1: one after another in the run's
# own process). Sharded stages run
# their chunks in `workers` local processes when stages run one after another (workers: 1 =
# in-process), else as tasks of the same stage workers. Both are execution-only: never in a key.
kind: local
workers: 2
stages: auto

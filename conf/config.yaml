# Motorlab root config. Groups are the swap points; experiments (conf/experiment/) are override files.
defaults:
  - plant: toy
  - muscles: mujoco   # finger muscle model (conf/muscles/): the finger plants merge it (plant.muscle_model)
  - design: uniform
  - learner: knn
  - scale: quick
  - pipeline: reaching
  - executor: local
  - controller: null
  - task: null
  - logger: null     # logger=mlflow: MLflow tracking
  - _self_
  - experiment: null
  - override hydra/help: motorlab

name: ${hydra:job.config_name}
seed: 0
cache_salt: ""
store: null        # null: $MOTORLAB_STORE, else artifacts/ beside the code
outputs: null      # stage names to produce; null: the pipeline's report stage
objective: null    # a table metric (e.g. error_cm) each job returns to the sweeper (hydra/sweeper=optuna)
remote:            # a remote store as a run-cache (`motorlab remote add NAME URL`)
  name: null       # a remote's name (null: the default remote)
  url: null        # or a URL (s3://bucket/prefix, gs://…, file:///path) for machines without the config
  pull: false      # true: look a missing stage up on the remote before computing it
  push: false      # true: send every commit to the remote too (first complete writer wins)

# -- workspace diagnostics (the diagnose stage; README "Design ranges and diagnostics") --
diagnostics:
  strict: false       # true: a degenerate training design fails the run (exit 1, one line)
  max_at_limit: 0.5   # degenerate when more than this fraction of settled samples rest on a joint limit
  min_settled: 0.9    # ... or fewer than this fraction of all samples settle

hydra:
  job:
    chdir: false
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}-${motorlab_uid:}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}-${motorlab_uid:}
    subdir: ${hydra.job.num}
  callbacks:
    motorlab:
      _target_: motorlab.pipeline.cli.app.MotorlabCallback

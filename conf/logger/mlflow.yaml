# @package _global_
# MLflow tracking (pip install 'motorlab[mlflow]'): each job is logged as an MLflow run — the
# overrides as params, every table metric, the store keys as tags, the report directory (with the
# MCAP rollouts) as artifacts; a sweep is a parent run with one nested child per job.
# `motorlab run experiment=table_4_1 logger=mlflow`, then `mlflow ui --backend-store-uri sqlite:///mlflow.db`.
logger:
  name: mlflow
  tracking_uri: sqlite:///mlflow.db   # MLflow's own local default, in the working directory
  experiment_name: ${name}            # the MLflow experiment (default: the Motorlab experiment)
  artifacts: true                     # log report/ (tables, figures, rollouts) as artifacts
hydra:
  callbacks:
    mlflow:
      _target_: motorlab.pipeline.results.mlflow_logger.MlflowCallback
      tracking_uri: ${logger.tracking_uri}
      experiment_name: ${logger.experiment_name}
      artifacts: ${logger.artifacts}

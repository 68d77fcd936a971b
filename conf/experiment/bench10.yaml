# @package _global_
# A 10-stage toy pipeline (3 learners fanned out) used by benchmarks/run.py cached_rerun.
defaults:
  - override /plant: toy
  - override /pipeline: reaching_sweep
  - override /learner: knn

name: bench10
params:
  sweep_param: learner.n_neighbors
  sweep_values: [1, 3, 5]
  sweep_label: k
  columns: [error_cm, query_time_s, activation_size]
  thesis: {}

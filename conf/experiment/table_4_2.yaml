# @package _global_
# Thesis table 4.2: feed-forward nets with 1..12 hidden units in one layer (MATLAB fitnet(n); see
# conf/learner/mlp.yaml for why "hidden layers" is read as hidden units), inputs standardised as
# MATLAB's fitnet does (mlp_scaled). The thesis stopped training at 3 h; we stop at
# scale.mlp_max_iter L-BFGS iterations.
defaults:
  - override /plant: finger
  - override /design: grid
  - override /learner: mlp_scaled
  - override /pipeline: reaching_sweep

name: table_4_2
learner:
  _args_:
    - _target_: sklearn.preprocessing.StandardScaler
    - _target_: sklearn.neural_network.MLPRegressor
      hidden_layer_sizes: 10
      activation: tanh
      solver: lbfgs
      alpha: 0.0001
      max_iter: ${scale.mlp_max_iter}
      random_state: 0
params:
  sweep_param: learner._args_.1.hidden_layer_sizes
  sweep_values: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
  sweep_label: hidden
  columns: [error_cm, build_time_s, query_time_s, query_time_single_s, activation_size]
  thesis:
    "1": {error_cm: 4.64, build_time_s: 2035, query_time_s: 0.012, activation_size: 0.820}
    "2": {error_cm: 2.26, build_time_s: 3631, query_time_s: 0.016, activation_size: 0.921}
    "3": {error_cm: 2.28, build_time_s: 3066, query_time_s: 0.015, activation_size: 0.988}
    "4": {error_cm: 1.91, build_time_s: 10802, query_time_s: 0.016, activation_size: 1.011}
    "5": {error_cm: 1.53, build_time_s: 1449, query_time_s: 0.014, activation_size: 1.045}
    "6": {error_cm: 1.53, build_time_s: 10802, query_time_s: 0.014, activation_size: 1.059}
    "7": {error_cm: 1.38, build_time_s: 5328, query_time_s: 0.015, activation_size: 1.103}
    "8": {error_cm: 1.54, build_time_s: 10802, query_time_s: 0.015, activation_size: 1.093}
    "9": {error_cm: 1.17, build_time_s: 10802, query_time_s: 0.014, activation_size: 1.116}
    "10": {error_cm: 1.05, build_time_s: 3266, query_time_s: 0.016, activation_size: 1.121}
    "11": {error_cm: 1.41, build_time_s: 7053, query_time_s: 0.020, activation_size: 1.155}
    "12": {error_cm: 1.24, build_time_s: 7572, query_time_s: 0.019, activation_size: 1.160}

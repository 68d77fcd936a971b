# @package _global_
# Thesis table 4.3: random forests, min node size 5, 10..120 trees.
defaults:
  - override /plant: finger
  - override /design: grid
  - override /learner: rf
  - override /pipeline: reaching_sweep

name: table_4_3
params:
  sweep_param: learner.n_estimators
  sweep_values: [10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 110, 120]
  sweep_label: trees
  columns: [error_cm, build_time_s, query_time_s, query_time_single_s, activation_size]
  thesis:
    "10": {error_cm: 0.55, build_time_s: 4.39, query_time_s: 0.11, activation_size: 0.736}
    "20": {error_cm: 0.50, build_time_s: 7.30, query_time_s: 0.18, activation_size: 0.737}
    "30": {error_cm: 0.49, build_time_s: 11.19, query_time_s: 0.28, activation_size: 0.736}
    "40": {error_cm: 0.46, build_time_s: 14.57, query_time_s: 0.37, activation_size: 0.737}
    "50": {error_cm: 0.47, build_time_s: 18.34, query_time_s: 0.47, activation_size: 0.735}
    "60": {error_cm: 0.46, build_time_s: 22.18, query_time_s: 0.58, activation_size: 0.735}
    "70": {error_cm: 0.45, build_time_s: 25.76, query_time_s: 0.68, activation_size: 0.736}
    "80": {error_cm: 0.46, build_time_s: 29.19, query_time_s: 0.77, activation_size: 0.734}
    "90": {error_cm: 0.45, build_time_s: 33.13, query_time_s: 0.88, activation_size: 0.736}
    "100": {error_cm: 0.44, build_time_s: 36.87, query_time_s: 1.01, activation_size: 0.736}
    "110": {error_cm: 0.45, build_time_s: 40.24, query_time_s: 1.07, activation_size: 0.734}
    "120": {error_cm: 0.45, build_time_s: 46.89, query_time_s: 1.21, activation_size: 0.734}

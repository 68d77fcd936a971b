# @package _global_
# Thesis table 4.1: kNN over locality-sensitive hashing (m=20, L=30), k = 1, 4, ..., 34.
defaults:
  - override /plant: finger
  - override /design: grid
  - override /learner: lsh
  - override /pipeline: reaching_sweep

name: table_4_1
params:
  sweep_param: learner.n_neighbors
  sweep_values: [1, 4, 7, 10, 13, 16, 19, 22, 25, 28, 31, 34]
  sweep_label: k
  columns: [error_cm, query_time_s, query_time_single_s, activation_size, build_time_s]
  thesis:
    "1": {error_cm: 0.19, query_time_s: 0.0058, activation_size: 0.948}
    "4": {error_cm: 0.41, query_time_s: 0.0059, activation_size: 0.939}
    "7": {error_cm: 0.40, query_time_s: 0.0059, activation_size: 0.942}
    "10": {error_cm: 0.39, query_time_s: 0.0058, activation_size: 0.942}
    "13": {error_cm: 0.41, query_time_s: 0.0059, activation_size: 0.940}
    "16": {error_cm: 0.40, query_time_s: 0.0059, activation_size: 0.941}
    "19": {error_cm: 0.36, query_time_s: 0.0061, activation_size: 0.940}
    "22": {error_cm: 0.36, query_time_s: 0.0061, activation_size: 0.940}
    "25": {error_cm: 0.36, query_time_s: 0.0060, activation_size: 0.940}
    "28": {error_cm: 0.36, query_time_s: 0.0062, activation_size: 0.940}
    "31": {error_cm: 0.34, query_time_s: 0.0062, activation_size: 0.940}
    "34": {error_cm: 0.36, query_time_s: 0.0065, activation_size: 0.939}

# @package _global_
# Thesis table 4.4: the best predictor of each family (1-NN, NN with 10 hidden units, RF with 100
# trees). The thesis's 1-NN used LSH; the exact KD-tree 1-NN is added as a fourth row.
defaults:
  - /learner@params.family.lsh: lsh
  - /learner@params.family.knn: knn
  - /learner@params.family.mlp: mlp_scaled
  - /learner@params.family.rf: rf
  - override /plant: finger
  - override /design: grid
  - override /learner: lsh
  - override /pipeline: reaching_sweep

name: table_4_4
params:
  family:
    mlp:
      _args_:
        - _target_: sklearn.preprocessing.StandardScaler
        - _target_: sklearn.neural_network.MLPRegressor
          hidden_layer_sizes: 10
          activation: tanh
          solver: lbfgs
          alpha: 0.0001
          max_iter: ${scale.mlp_max_iter}
          random_state: 0
  sweep_param: learner
  sweep_values: ["${params.family.lsh}", "${params.family.mlp}", "${params.family.rf}", "${params.family.knn}"]
  sweep_labels: [1-NN, NN(10), RF(100), 1-NN (KD-tree)]
  sweep_label: predictor
  columns: [error_cm, build_time_s, query_time_s, query_time_single_s, activation_size]
  thesis:
    1-NN: {error_cm: 0.19, build_time_s: 2.20, query_time_s: 0.0058}
    NN(10): {error_cm: 1.05, build_time_s: 3266, query_time_s: 0.027}
    RF(100): {error_cm: 0.44, build_time_s: 36.87, query_time_s: 1.01}

# mlp.yaml behind a StandardScaler on the inputs, as MATLAB's fitnet normalises its inputs
# (mapminmax) before training. Sweep the hidden units with
#   learner._args_.1.hidden_layer_sizes=1,2,...,12
_target_: sklearn.pipeline.make_pipeline
_convert_: all
_args_:
  - _target_: sklearn.preprocessing.StandardScaler
  - _target_: sklearn.neural_network.MLPRegressor
    hidden_layer_sizes: 10
    activation: tanh
    solver: lbfgs
    alpha: 0.0001
    max_iter: 1000
    random_state: 0

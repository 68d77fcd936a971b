# Feed-forward net, one hidden layer (thesis §4.4). The thesis's "1-12 hidden layers" is read as
# 1-12 hidden units in ONE layer (MATLAB fitnet(n)); we reproduce that: sweep hidden_layer_sizes
# = 1..12 (an int means one layer of that many units; a list such as [10, 10] means several
# layers). lbfgs is the closest scikit-learn solver to MATLAB's Levenberg-Marquardt (both
# quasi-second-order, full batch); tanh = MATLAB's tansig; max_iter 1000 = trainlm's default
# epochs. No input scaling here (see mlp_scaled.yaml for MATLAB-style normalised inputs).
_target_: sklearn.neural_network.MLPRegressor
_convert_: all
hidden_layer_sizes: 10
activation: tanh
solver: lbfgs
alpha: 0.0001
max_iter: 1000
random_state: 0

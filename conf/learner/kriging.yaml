# Universal kriging (learners/kriging.py): linear trend [1, u], power-exponential correlation,
# theta per input, MLE of (theta, rho) by L-BFGS-B (thesis eq. 3.6-3.7). optimizer: manual uses theta, rho as given.
_target_: motorlab.learners.kriging.KrigingRegressor
_convert_: all
trend: linear
theta: 2.0
rho: 2.0
theta_mode: per_input
output_params: shared
optimizer: mle
theta_bounds: [1.0e-4, 1.0e3]
rho_bounds: [0.1, 2.0]
nugget: 1.0e-10
input_scaling: none
clip: null
max_iter: 200
n_starts: 1

# The thesis's inverse model (§3.2.3): pose (moving points, standardised to [0,1]) -> activation,
# one theta shared over all inputs, one predictor per muscle, outputs clamped to [0, 1].
_target_: motorlab.learners.kriging.KrigingRegressor
_convert_: all
trend: linear
theta: 1.0
rho: 2.0
theta_mode: shared
output_params: per_output
optimizer: mle
theta_bounds: [1.0e-4, 1.0e3]
rho_bounds: [0.1, 2.0]
nugget: 1.0e-10
input_scaling: minmax
clip: [0.0, 1.0]
max_iter: 200
n_starts: 1

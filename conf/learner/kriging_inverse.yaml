# The thesis's inverse model (§3.2.3): pose (moving points, standardised to [0,1]) -> activation,
# one theta shared over all inputs, one predictor per muscle, outputs clamped to [0, 1].
defaults:
  - kriging
theta: 1.0
theta_mode: shared
output_params: per_output
input_scaling: minmax
clip: [0.0, 1.0]

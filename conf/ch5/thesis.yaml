# @package params.ch5
# The thesis-literal chapter-5 configuration (the tables as before the hold task, the anchored regulariser and the kd cap): beta*||u||^2 (eq. 5.7),
# lengths in metres, the thesis's one-step model, the smoothing weights re-selected for each
# gain-scheduled controller, grids as given.
#   motorlab run experiment=table_5_2 ch5=thesis
regulariser: norm
qp_units: si
model: one_step
carry_over: false
reselect_weights: true
extend_edges: 0
weights: ${params.select.weights}
trial_hold: null
trial: 0.5         # the first half-lap of the evaluation circle (as before the trial option)
schedule_weights: ${params.select.weights}
kd_eff_max: null
ueq_k: null        # u_eq by 1-NN (§5.5), not selected
ueq_lead: null     # u_eq at q_r itself ("we ... ignore the target velocity", §5.5), not selected
kd_eff_min: null   # no damping floor, not selected
kd_eff_max_candidates: null   # the cap (kd_eff_max: null above, none) is not selected

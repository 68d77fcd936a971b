# Thesis §5.1 baseline: one AVM at the initial configuration, fixed PD gains, no smoothing.
# The root of the five presets: variable_avm, smoothed, gain_scheduled and passive extend it (defaults:).
_target_: motorlab.controllers.hierarchical.HierarchicalController
avm: fixed
avm_k: 3
gains: fixed
kp: 1.9          # the thesis's selected baseline gains; the pipeline's select_gains stage overrides them
kd: 7.6          # thesis convention: before x dt/2
gains_k: 30
gains_scale: 1.0    # level of Algorithm 3's gains; the select_schedule stage overrides it
kd_scale: 1.0       # extra damping on Algorithm 3's kd; select_schedule overrides it
gains_metric: standardized   # position and velocity scaled comparably in the gains lookup
passive: false
alpha: 1.0
beta: 0.0
gamma: 0.0
dt: 0.003
# The chapter-5 options (conf/ch5/: ch5=default | thesis; outside a chapter-5 experiment the default's values):
regulariser: ${oc.select:params.ch5.regulariser,equilibrium}   # beta term: ||u - u_eq(q_r)||^2 | norm: ||u||^2
qp_units: ${oc.select:params.ch5.qp_units,relative}           # beta, gamma relative to a muscle's |R e_i|^2 | si | cm
model: ${oc.select:params.ch5.model,one_step}                 # one-step model: thesis (one_step) | carry_over (A)
kd_eff_max: ${oc.select:params.ch5.kd_eff_max,null}           # cap on kd*dt/2: auto = min(1, 1/mean carry-over) | number | null (thesis)

# Thesis §5.5: + passive-dynamics compensation v_p = R(q_t) u_eq, u_eq = 1-NN over the equilibrium pairs.
# Extends gain_scheduled.yaml (the thesis's components are cumulative); only what changes is here.
defaults:
  - gain_scheduled
  - _self_

passive: true

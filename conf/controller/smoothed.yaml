# Thesis §5.3: + activation smoothing (alpha, beta, gamma; the select_smoothing stage overrides them).
# Extends variable_avm.yaml (the thesis's components are cumulative); only what changes is here.
defaults:
  - variable_avm
  - _self_

alpha: 0.984
beta: 0.014
gamma: 0.002

# @package _global_
# Beyond the thesis: table 5.2 with Algorithm 2's probe held for 2 controller steps (6 ms) instead of 1.
# The finger's muscles rise with a 10 ms time constant, so a 3 ms probe sees only the start of a
# muscle's effect and the AVM under-predicts what a held activation does per step. 2 steps is the
# best of the sweep  motorlab run -m experiment=table_5_2 params.avm_probe_steps=1,2,3,5  (see the
# README); everything else (identification, selection, evaluation) is table 5.2's.
defaults:
  - table_5_2
  - _self_

name: table_5_2_probe
params:
  avm_probe_steps: 2

# Thesis §5.2: configuration-dependent AVM (IDW mean of the 3 nearest of the AVM table).
# Extends baseline.yaml (the thesis's components are cumulative); only what changes is here.
defaults:
  - baseline
  - _self_

avm: variable

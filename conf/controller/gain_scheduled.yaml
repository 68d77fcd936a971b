# Thesis §5.4: + gain scheduling (IDW mean of the 30 nearest of the gains table, by position and velocity).
# Extends smoothed.yaml (the thesis's components are cumulative); only what changes is here.
defaults:
  - smoothed
  - _self_

gains: scheduled

# @package _global_
# One controller of table 5.2 (3-D circle, free fingertip): the `controller` group.
#   motorlab run experiment=track_3d controller=baseline
#   motorlab run -m experiment=track_3d controller=baseline,variable_avm,passive   # one comparison table
# Everything but the closed-loop run is table 5.2's (identification, the automatic selections over
# the five presets in params.controllers), so its jobs share those artifacts with each other and
# with table_5_2; `controller.*` overrides change only the `track` stage (and the report).
defaults:
  - table_5_2
  - override /pipeline: tracking_single
  - override /controller: passive
  - _self_

name: track_3d

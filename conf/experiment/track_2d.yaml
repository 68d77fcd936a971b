# @package _global_
# One controller of table 5.1 (2-D circle, fingertip on the tablet): the `controller` group.
#   motorlab run experiment=track_2d controller=baseline
#   motorlab run -m experiment=track_2d controller=baseline,variable_avm,passive   # one comparison table
# Everything but the closed-loop run is table 5.1's (identification, the automatic selections over
# the five presets in params.controllers), so its jobs share those artifacts with each other and
# with table_5_1; `controller.*` overrides change only the `track` stage (and the report).
defaults:
  - table_5_1
  - override /pipeline: tracking_single
  - override /controller: passive
  - _self_

name: track_2d

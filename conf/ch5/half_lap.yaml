# @package params.ch5
# The default chapter-5 configuration with the selections' trial of before the full-lap trial: the
# first half-lap of the evaluation circle, no lookup lead selected (tables 5.1 / 5.2 as at 3eadb70).
#   motorlab run experiment=table_5_1 scale=thesis ch5=half_lap
defaults:
  - default
  - _self_

trial: 0.5
ueq_lead: null

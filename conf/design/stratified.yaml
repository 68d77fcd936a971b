# One uniform random point in each of n equal cells of a grid (levels: null -> ceil(n^(1/dim))
# per axis; if that grid has more than n cells, n distinct cells are drawn at random).
_target_: motorlab.stages.design.Design
kind: stratified
levels: null
# Design range (every kind): low / high in actuator control units, a number or one per actuator;
# null = the plant's default (plant.design_low / design_high), else the ctrlrange. high: auto
# picks the largest per-actuator bounds keeping at most auto_target of a pilot design of
# auto_pilot samples at a joint limit (null: 0.2 and 64). Checked at plan time.
low: null
high: null
auto_target: null
auto_pilot: null

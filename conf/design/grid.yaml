# Regular grid in activation space (thesis §4.2: 39,000 grid samples over 6 muscles), rows in
# itertools.product order (last muscle fastest). levels: null -> ceil(n^(1/dim)) per axis (n =
# 39000, dim = 6 -> 6 levels, 0, 0.2, ..., 1, 46,656 points); subset: even keeps n of them at
# evenly spaced product-order positions (first: the first n). For a complete grid give levels,
# e.g. levels: [6, 6, 6, 6, 6, 5] with n = 38880. n and dim come from the scale and the plant.
_target_: motorlab.stages.design.Design
kind: grid
levels: null
subset: even
# Design range (every kind): low / high in actuator control units, a number or one per actuator;
# null = the plant's default (plant.design_low / design_high), else the ctrlrange. high: auto
# picks the largest per-actuator bounds keeping at most auto_target of a pilot design of
# auto_pilot samples at a joint limit (null: 0.2 and 64). Checked at plan time.
low: null
high: null
auto_target: null
auto_pilot: null

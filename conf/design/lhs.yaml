# Plain random Latin hypercube (thesis §5.4: "500 activations in a Latin hypercube").
_target_: motorlab.stages.design.Design
kind: lhs
centered: false
# Design range (every kind): low / high in actuator control units, a number or one per actuator;
# null = the plant's default (plant.design_low / design_high), else the ctrlrange. high: auto
# picks the largest per-actuator bounds keeping at most auto_target of a pilot design of
# auto_pilot samples at a joint limit (null: 0.2 and 64). Checked at plan time.
low: null
high: null
auto_target: null
auto_pilot: null

# Maximin Latin hypercube (thesis ch. 3: 350 points in 7-D, maximin criterion): best of n_starts
# random LHS, then n_iter coordinate swaps that lower the Morris-Mitchell phi_50 criterion.
# n_iter: null -> 20 n (0.35 s for 350 x 7, 0.5 s for 500 x 6).
_target_: motorlab.stages.design.Design
kind: maximin_lhs
centered: false
n_starts: 5
n_iter: null
# Design range (every kind): low / high in actuator control units, a number or one per actuator;
# null = the plant's default (plant.design_low / design_high), else the ctrlrange. high: auto
# picks the largest per-actuator bounds keeping at most auto_target of a pilot design of
# auto_pilot samples at a joint limit (null: 0.2 and 64). Checked at plan time.
low: null
high: null
auto_target: null
auto_pilot: null

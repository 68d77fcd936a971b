# The MuJoCo index finger (plants/finger/): 4 DoF, six muscles DI, EDC, FDP, FDS, LU, PI; q = fingertip (m).
defaults:
  - _self_
  - /muscles@_here_: ${muscles}   # muscle_model from the `muscles` group (conf/muscles/; mujoco sets none)
_target_: motorlab.plants.finger.Finger
variant: free
speed_tol: 5.0e-4
act_tol: 1.0e-3
hold_time: 0.02
min_time: 0.05
max_time: 3.0
chunk_time: 0.05
limit_margin: 0.01
n_threads: 2
extra_gain_activations: [{EDC: 1.0}, {EDC: 1.0, LU: 1.0}]
# default design range of this model (design.low / design.high win; null = the ctrlrange;
# design_high may be auto). See README "Design ranges and diagnostics".
design_low: null
design_high: null

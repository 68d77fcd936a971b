# @package _global_
# Thesis table 5.2: tracing a circle in free space (3-D, q1q3 plane), five controllers.
defaults:
  - /ch5: default          # ch5=thesis for the thesis-literal controllers and selections
  - /controller@params.controllers.baseline: baseline
  - /controller@params.controllers.variable_avm: variable_avm
  - /controller@params.controllers.smoothed: smoothed
  - /controller@params.controllers.gain_scheduled: gain_scheduled
  - /controller@params.controllers.passive: passive
  - override /plant: finger
  - override /design: grid
  - override /task: circle_3d
  - override /pipeline: tracking

name: table_5_2
params:
  dt: 0.003
  plane: q1q3             # task=waypoints: the plane of the figures
  avm_probe_steps: 1   # Algorithm 2 probe length in controller steps (1 = the thesis; see controllers/identify.py)
  durations_ms: [50, 100, 200, 300, 400, 600, 800, 1000, 1300, 1600, 2000]
  select:                       # §5.1.1 / §5.3.1 automatic selection on the trial task (params.ch5.trial)
    kp: [1.9, 30, 60, 100, 200, 300, 600]          # the thesis's 1.9 / 7.6 are candidates
    kd: [7.6, 30, 100, 300, 600, 1000, 1500]       # kd before x dt/2
    # (alpha, beta, gamma): the thesis's choice and milder ones; beta = 0 rows smooth by rate only
    weights: [[1.0, 0.0, 0.0], [0.984, 0.014, 0.002], [0.998, 0.0015, 0.0005],
              [0.99, 0.0, 0.01], [0.95, 0.0, 0.05], [0.9, 0.0, 0.1]]
    smoothing_tolerance: 0.1   # smoothing: the smoothest weights within 10 % of the best average error
    gains_scale: [0.0625, 0.125, 0.25, 0.5, 1.0]   # level of Algorithm 3's gains (1 = as is)
    kd_scale: [1.0, 2.0, 4.0, 8.0, 16.0, 32.0]     # extra damping on Algorithm 3's kd
    trial_laps: ${oc.select:params.ch5.trial,0.5}   # a number (laps of the evaluation circle) or a trial spec
  hold_task:                    # the tables' hold_* columns (tasks.HoldTask; conf/task/hold.yaml)
    _target_: motorlab.tasks.HoldTask
    n_points: 3                 # equilibria of the training data, inside the workspace's 20-80 % box
    seed: 0
    settle: 0.3                 # s unscored per point, then
    duration: 0.6               # s held and scored
    plane: q1q3
    dt: ${params.dt}
  thesis:
    baseline: {avg_error_cm: 0.168, max_error_cm: 0.549}
    variable_avm: {avg_error_cm: 0.0849, max_error_cm: 0.280}
    smoothed: {avg_error_cm: 0.0621, max_error_cm: 0.306}
    gain_scheduled: {avg_error_cm: 0.0378, max_error_cm: 0.215}
    passive: {avg_error_cm: 0.0296, max_error_cm: 0.160}

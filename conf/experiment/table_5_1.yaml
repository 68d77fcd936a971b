# @package _global_
# Thesis table 5.1: tracing a circle with the fingertip held on a tablet (2-D), five controllers.
defaults:
  - /controller@params.controllers.baseline: baseline
  - /controller@params.controllers.variable_avm: variable_avm
  - /controller@params.controllers.smoothed: smoothed
  - /controller@params.controllers.gain_scheduled: gain_scheduled
  - /controller@params.controllers.passive: passive
  - override /plant: finger_tablet
  - override /design: grid
  - override /task: circle_2d
  - override /pipeline: tracking

name: table_5_1
params:
  dt: 0.003
  durations_ms: [50, 100, 200, 300, 400, 600, 800, 1000, 1300, 1600, 2000]
  select:                       # §5.1.1 / §5.3.1 automatic selection on a half-lap trial
    kp: [1.9, 10, 30, 100, 300]
    kd: [7.6, 30, 100, 300]
    weights: [[1.0, 0.0, 0.0], [0.984, 0.014, 0.002], [0.998, 0.0015, 0.0005], [0.9995, 0.0004, 0.0001]]
    trial_laps: 0.5
  thesis:
    baseline: {avg_error_cm: 0.133, max_error_cm: 0.208}
    variable_avm: {avg_error_cm: 0.0420, max_error_cm: 0.142}
    smoothed: {avg_error_cm: 0.0221, max_error_cm: 0.160}
    gain_scheduled: {avg_error_cm: 0.0282, max_error_cm: 0.131}
    passive: {avg_error_cm: 0.0218, max_error_cm: 0.0321}

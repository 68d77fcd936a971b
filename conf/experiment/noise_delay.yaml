# @package _global_
# Beyond the thesis (its §6.2): how the full controller (passive) degrades with sensory noise
# (cm, Gaussian on the observed fingertip), sensory delay (ms) and motor noise (Gaussian on the
# activations), on the 3-D circle. The training data is shared with table_5_2 (the same stage keys);
# identification and selections use the thesis's controller options (no ch5 group), the selections
# on table_5_2's default trial.
defaults:
  - /controller@params.controllers.baseline: baseline
  - /controller@params.controllers.smoothed: smoothed
  - /controller@params.controllers.gain_scheduled: gain_scheduled
  - /controller@params.controllers.passive: passive
  - override /plant: finger
  - override /design: grid
  - override /task: circle_3d
  - override /pipeline: tracking_disturbance

name: noise_delay
params:
  dt: 0.003
  avm_probe_steps: 1   # Algorithm 2 probe length in controller steps (1 = the thesis; see controllers/identify.py)
  durations_ms: [50, 100, 200, 300, 400, 600, 800, 1000, 1300, 1600, 2000]
  select:                       # §5.1.1 / §5.3.1 automatic selection on the trial task (never the evaluation circle)
    kp: [1.9, 30, 60, 100, 200, 300, 600]          # the thesis's 1.9 / 7.6 are candidates
    kd: [7.6, 30, 100, 300, 600, 1000, 1500]       # kd before x dt/2
    # (alpha, beta, gamma): the thesis's choice and milder ones; beta = 0 rows smooth by rate only
    weights: [[1.0, 0.0, 0.0], [0.984, 0.014, 0.002], [0.998, 0.0015, 0.0005],
              [0.99, 0.0, 0.01], [0.95, 0.0, 0.05], [0.9, 0.0, 0.1]]
    smoothing_tolerance: 0.1   # smoothing: the smoothest weights within 10 % of the best average error
    gains_scale: [0.0625, 0.125, 0.25, 0.5, 1.0]   # level of Algorithm 3's gains (1 = as is)
    kd_scale: [1.0, 2.0, 4.0, 8.0, 16.0, 32.0]     # extra damping on Algorithm 3's kd
    trial_laps: [{laps: 1.0, radius_scale: 0.9}, {laps: 1.0, radius_scale: 1.1}]   # as conf/ch5/default.yaml
  disturbances:
    - {sensory_noise_cm: 0.0, sensory_delay_ms: 0.0, motor_noise: 0.0}
    - {sensory_noise_cm: 0.01}
    - {sensory_noise_cm: 0.05}
    - {sensory_noise_cm: 0.1}
    - {sensory_delay_ms: 3.0}
    - {sensory_delay_ms: 9.0}
    - {sensory_delay_ms: 30.0}
    - {motor_noise: 0.01}
    - {motor_noise: 0.05}
    - {motor_noise: 0.1}
  disturbance_labels: [none, noise 0.01 cm, noise 0.05 cm, noise 0.1 cm, delay 3 ms, delay 9 ms, delay 30 ms,
                       motor 0.01, motor 0.05, motor 0.1]
  thesis: {}

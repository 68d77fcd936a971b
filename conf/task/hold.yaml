# Holding still targets (beyond the thesis): the target sits at each of n_points
# equilibria of the workspace (or the given points, m) for `duration` s after `settle` s
# unscored; hold error = mean distance over the held parts. See tasks/__init__.py (HoldTask).
#   motorlab run experiment=track_3d task=hold
_target_: motorlab.tasks.HoldTask
points: null
n_points: 3
seed: 0
settle: 0.3
duration: 0.6
plane: ${oc.select:params.plane,q1q2}
dt: 0.003
hold: 0.0
sensory_noise_cm: 0.0
sensory_delay_ms: 0.0
motor_noise: 0.0

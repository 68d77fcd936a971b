# The thesis's 3-D task: a circle in the q1q3 plane, fingertip free (plant=finger).
# Radius and period are not given by the thesis: radius = 15 % of the smaller 5-95 % workspace
# extent of the plane's axes, 2 s per lap; centre (placement: reachable) = the equilibrium near the
# workspace median whose circle stays closest to the sampled workspace (placement: median = the
# median itself). See tasks/__init__.py.
_target_: motorlab.tasks.CircleTask
plane: q1q3
centre: null
radius: null
radius_fraction: 0.15
placement: reachable
n_candidates: 2000
period: 2.0
laps: 1.0
phase: 0.0
dt: 0.003
hold: 0.3
sensory_noise_cm: 0.0
sensory_delay_ms: 0.0
motor_noise: 0.0

# A trajectory from a CSV of timed waypoints (columns t, x, y, z; metres), PCHIP-interpolated:
#   motorlab run experiment=table_5_2 task=waypoints task.csv=path/to/traj.csv
_target_: controllers.tasks.WaypointTask
csv: ???
offset: null
dt: 0.003
hold: 0.3
sensory_noise_cm: 0.0
sensory_delay_ms: 0.0
motor_noise: 0.0

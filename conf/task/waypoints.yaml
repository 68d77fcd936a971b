# A trajectory from a CSV of timed waypoints, PCHIP-interpolated (tasks/__init__.py):
#   motorlab run experiment=track_3d task=waypoints task.csv=path/to/traj.csv
# Columns (header row): t (or time, s), x, y, z (m; the fingertip position; z, or y and z, may be
# left out: taken from the workspace centre); other columns are ignored. At least two rows,
# finite numbers, strictly increasing times: `motorlab plan` rejects anything else with the
# file, line and reason. 2-D experiments (track_2d, table_5_1: params.project_waypoints) project
# the waypoints on the tablet plane; `plane` (params.plane of the experiment) is the figures' plane.
_target_: motorlab.tasks.WaypointTask
csv: ???
plane: ${oc.select:params.plane,q1q2}
project: ${oc.select:params.project_waypoints,false}
offset: null
dt: 0.003
hold: 0.3
sensory_noise_cm: 0.0
sensory_delay_ms: 0.0
motor_noise: 0.0

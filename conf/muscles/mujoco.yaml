# Finger muscle model "mujoco" (the default): MuJoCo muscles, 10 / 40 ms activation dynamics,
# Hill-type curves (plants/finger/muscles_mujoco.xml). Sets nothing: it is the Finger's default,
# so every cache key stays as it was.
# The finger plants (conf/plant/finger.yaml) merge the chosen option into their own node
# (`- /muscles@_here_: ${muscles}` in their defaults); the root keeps it under `muscles:`.

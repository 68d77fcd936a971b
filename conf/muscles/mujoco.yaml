# @package plant
# Finger muscle model "mujoco" (the default): MuJoCo muscles, 10 / 40 ms activation dynamics,
# Hill-type curves (plants/finger/muscles_mujoco.xml). Sets nothing: it is the Finger's default,
# so every cache key stays as it was.

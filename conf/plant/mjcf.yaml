# Any MuJoCo model with muscle or general actuators and an end-effector site:
#   motorlab run experiment=table_4_1 plant=mjcf plant.model=path/to/model.xml plant.site=hand plant._muscles_=8
# actuators: null = all actuators in model order (set _muscles_ to their count).
_target_: plants.mjcf.MjcfPlant
_muscles_: ???
model: ???
site: ???
actuators: null
keyframe: null
speed_tol: 5.0e-4
act_tol: 1.0e-3
hold_time: 0.02
min_time: 0.05
max_time: 3.0
chunk_time: 0.05
limit_margin: 0.01
n_threads: 2
extra_gain_activations: []

# Any MuJoCo model with muscle or general actuators and an end-effector site:
#   motorlab run experiment=table_4_1 plant=mjcf plant.model=path/to/model.xml plant.site=hand
# actuators: null = all actuators in model order, or a subset by name: plant.actuators=[a,b,c].
# The design's dimension is the actuator count (read from the model), and the model files the
# cache keys hash are the MJCF and everything it includes or loads (MjcfPlant.model_files()).
# `motorlab plan` already parses and compiles the model and checks the site and actuators.
_target_: motorlab.plants.mjcf.MjcfPlant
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
# default design range of this model (design.low / design.high win; null = the ctrlrange;
# design_high may be auto). See README "Design ranges and diagnostics".
design_low: null
design_high: null

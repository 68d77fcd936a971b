# Finger muscle model "thesis" (thesis §4.1, Fig. 4.2): tension piecewise linear in tendon
# length, shifted by activation, no activation state (plants/finger/muscles_thesis.xml).
#   motorlab run experiment=table_5_2 muscles=thesis
# The finger plants (conf/plant/finger.yaml) merge the chosen option into their own node
# (`- /muscles@_here_: ${muscles}` in their defaults); the root keeps it under `muscles:`.
# Other plants take no muscle model and do not read this group: an experiment without a finger
# refuses muscles= at pre-validation ("muscles: the config group 'muscles' is not read by any
# stage ..."), and a composite (experiment=thesis muscles=thesis) switches its finger parts only.
muscle_model: thesis

# @package plant
# Finger muscle model "thesis" (thesis §4.1, Fig. 4.2): tension piecewise linear in tendon
# length, shifted by activation, no activation state (plants/finger/muscles_thesis.xml).
#   motorlab run experiment=table_5_2 muscles=thesis
# Only finger plants take muscle_model: on any other plant this is refused at pre-validation
# ("plant.muscle_model: unknown parameter of ...").
muscle_model: thesis

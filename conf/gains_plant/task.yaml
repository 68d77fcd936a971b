# @package _global_
# Where Algorithm 3 (§5.4) identifies the gains schedule: on the task's own plant (the default).
# In table 5.1 that is the finger with its fingertip on the tablet. Sets nothing, so every key
# and table stays as it was.
#   motorlab run experiment=table_5_1 gains_plant=free   # the thesis's way (conf/gains_plant/free.yaml)

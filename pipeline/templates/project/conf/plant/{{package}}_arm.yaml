# The project's plant: Motorlab's generic MuJoCo plant on models/arm.xml (four muscles, site "hand").
defaults:
  - mjcf            # Motorlab's conf/plant/mjcf.yaml: the settling parameters
  - _self_
_muscles_: 4
model: models/arm.xml
site: hand
n_threads: 2

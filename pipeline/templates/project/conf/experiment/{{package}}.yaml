# @package _global_
# The project's experiment: learn the arm's inverse model from simulated equilibria, then reach.
#   motorlab run experiment={{package}}
defaults:
  - override /plant: {{package}}_arm
  - override /design: uniform
  - override /learner: knn
  - override /pipeline: {{package}}

name: {{package}}
scale:
  n_train: 400
  n_test: 40

# @package _global_
# A sweep over learners: motorlab run -m experiment={{package}}_sweep
# (one job per value; the sweep's table lands in multirun/<date>/<time>/report/).
defaults:
  - override /plant: {{package}}_arm
  - override /design: uniform
  - override /learner: knn
  - override /pipeline: {{package}}

name: {{package}}_sweep
scale:
  n_train: 400
  n_test: 40

hydra:
  sweeper:
    params:
      learner: knn,rf

# @package _global_
# The toy experiment: the whole path in seconds (design -> simulate -> fit -> evaluate -> report).
defaults:
  - override /plant: toy
  - override /design: uniform
  - override /learner: knn
  - override /pipeline: reaching

name: toy

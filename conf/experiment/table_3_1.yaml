# @package _global_
# Thesis table 3.1: forward prediction u -> pose by kriging, manual (theta=2, rho=2) vs MLE
# correlation parameters; 350 maximin-LHD training points, 50 uniform random test points.
defaults:
  - override /plant: face_coupled   # today's membrane: plant=face
  - override /design: maximin_lhs
  - override /learner: kriging
  - override /pipeline: face_forward

name: table_3_1
params:
  thesis:
    manual: {avg_pose_error: 0.1093, max_pose_error: 0.2478}
    MLE: {avg_pose_error: 0.0246, max_pose_error: 0.060}

# @package _global_
# Thesis table 3.2: the 28 boundary poses (7 single-muscle + 21 two-muscle full activations):
# inverse kriging alone, Algorithm 1 local search from random starts, and kriging + local search.
defaults:
  - override /plant: face_coupled   # today's membrane: plant=face
  - override /design: maximin_lhs
  - override /learner: kriging_inverse
  - override /pipeline: face_inverse

name: table_3_2
params:
  local_search:               # Algorithm 1 (Kohl-Stone policy gradient, greedy acceptance)
    _target_: motorlab.stages.face_search.KohlStoneLocalSearch
    n_perturbations: 30
    epsilon: 0.01
    eta0: 0.1
    max_fails: 10
    max_iter: ${scale.face_max_iter}
    accept_ties: true
  thesis:
    regression only: {avg_pose_error: 0.2862, max_pose_error: 0.7394, activation_error: 0.4856}
    local search (random starts): {avg_pose_error: 0.0156, max_pose_error: 0.0316, iterations: 128.61, wall_s: 2140.8}
    regression + local search: {avg_pose_error: 0.0003, max_pose_error: 0.0028, iterations: 73.57, wall_s: 1198.8}
  thesis_extra:
    random_activation_error: 0.1423
    random_avg_pose_error: 0.0183
    random_max_pose_error: 0.1132
    boundary_activation_error: 0.4856
    n_exact: 20
    iterations_random: 128.61
    iterations_kriging: 73.57
    wall_s_random: 2140.8
    wall_s_kriging: 1198.8

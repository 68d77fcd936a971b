# Chapter 3, table 3.2: inverse kriging pose -> u on the 28 boundary poses, Algorithm 1 local
# search from random starts, and regression + local search. Shares train/test/range with table 3.1.
# The local searches (both starts) run one case per chunk in one sharded stage; the earlier
# serial form: face_inverse_serial.
name: face_inverse
report: report
stages:
  train_design:
    run: motorlab.stages.design.sample
    with: ["${design}", {n: "${scale.face_n_train}", dim: "${motorlab_actuators:${plant}}"}]
  train:
    run: motorlab.stages.face.forward_data
    inputs: {design: train_design}
    with: {plant: "${plant}"}
  test_design:
    run: motorlab.stages.face.uniform_activations
    with: {n_samples: "${scale.face_n_test}", n_muscles: "${motorlab_actuators:${plant}}"}
  test:
    run: motorlab.stages.face.forward_data
    inputs: {design: test_design}
    with: {plant: "${plant}"}
  # The per-point range r(p_i) in three stages: draw the activations (this stage's name fixes
  # its random draws: the same as the one-stage form, stages.face.pose_range), their poses'
  # extremes sharded over the executor (one chunk at quick scale: no worker pool), the range.
  pose_range:
    run: motorlab.stages.face.range_activations
    with: {n_samples: "${scale.face_n_range}", n_muscles: "${motorlab_actuators:${plant}}"}
  pose_extremes:
    run: motorlab.stages.face.pose_extremes
    inputs: {activations: pose_range}
    shard: {input: activations, size: "${scale.face_range_chunk}"}
    with: {plant: "${plant}"}
  point_range:
    run: motorlab.stages.face.range_from_extremes
    inputs: {extremes: pose_extremes}
    with: {threshold: 0.05}
  inverse:
    run: motorlab.stages.face.fit_inverse
    inputs: {train: train, pose_range: point_range}
    with: {learner: "${learner}"}
  boundary:
    run: motorlab.stages.face.boundary_poses
    with: {plant: "${plant}"}
  regression:
    run: motorlab.stages.face.evaluate_inverse
    inputs: {inverse_model: inverse, targets: boundary, pose_range: point_range}
    with: {plant: "${plant}", method: regression only}
  random_inverse:
    run: motorlab.stages.face.evaluate_inverse
    inputs: {inverse_model: inverse, targets: test, pose_range: point_range}
    with: {plant: "${plant}", method: random test poses}
  # Algorithm 1, one case per chunk: each case is its own cached entry and runs on the executor's
  # workers (a killed run resumes per case); its row carries its own seed, so the table does not
  # depend on the sharding (tests/face/test_stages.py). Both starts' cases run in one sharded
  # stage (search_runs): one worker pool for the two rows of table 3.2, not one per row.
  search_random_cases:
    run: motorlab.stages.face.search_cases
    inputs: {targets: boundary}
    with: {starts: random, max_cases: "${scale.face_cases}"}
  search_kriging_cases:
    run: motorlab.stages.face.search_cases
    inputs: {targets: boundary, inverse_model: inverse}
    with: {starts: kriging, max_cases: "${scale.face_cases}"}
  search_all_cases:
    run: motorlab.stages.face.all_search_cases
    inputs: {random: search_random_cases, kriging: search_kriging_cases}
  search_runs:
    run: motorlab.stages.face.local_search_cases
    inputs: {cases: search_all_cases, targets: boundary, pose_range: point_range}
    shard: {input: cases, size: 1}
    allow_nonfinite: true
    with: {plant: "${plant}", controller: "${params.local_search}", exact_tol: 0.01}
  search_random:
    run: motorlab.stages.face.local_search_summary
    inputs: {runs: search_runs, targets: boundary}
    with: {plant: "${plant}", starts: random}
  search_kriging:
    run: motorlab.stages.face.local_search_summary
    inputs: {runs: search_runs, targets: boundary}
    with: {plant: "${plant}", starts: kriging}
  report:
    run: motorlab.stages.report_face.face_search_report
    inputs: {targets: boundary, regression: regression, random_search: search_random,
             kriging_search: search_kriging, random_inverse: random_inverse, inverse_model: inverse}
    allow_nonfinite: true
    with: {plant: "${plant}", thesis: "${params.thesis}", thesis_extra: "${params.thesis_extra}"}

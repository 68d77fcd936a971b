# Chapter 3, table 3.2 as before the sharded local search: the two local searches run their cases one after another
# in one stage from one generator (reproduces the earlier tables exactly; `pipeline=face_inverse_serial`).
name: face_inverse_serial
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
  pose_range:
    run: motorlab.stages.face.pose_range
    with: {plant: "${plant}", n_samples: "${scale.face_n_range}", threshold: 0.05}
  inverse:
    run: motorlab.stages.face.fit_inverse
    inputs: {train: train, pose_range: pose_range}
    with: {learner: "${learner}"}
  boundary:
    run: motorlab.stages.face.boundary_poses
    with: {plant: "${plant}"}
  regression:
    run: motorlab.stages.face.evaluate_inverse
    inputs: {inverse_model: inverse, targets: boundary, pose_range: pose_range}
    with: {plant: "${plant}", method: regression only}
  random_inverse:
    run: motorlab.stages.face.evaluate_inverse
    inputs: {inverse_model: inverse, targets: test, pose_range: pose_range}
    with: {plant: "${plant}", method: random test poses}
  search_random:
    run: motorlab.stages.face.local_search
    inputs: {targets: boundary, pose_range: pose_range}
    with: {plant: "${plant}", starts: random, controller: "${params.local_search}",
           exact_tol: 0.01, max_cases: "${scale.face_cases}"}
  search_kriging:
    run: motorlab.stages.face.local_search
    inputs: {targets: boundary, pose_range: pose_range, inverse_model: inverse}
    with: {plant: "${plant}", starts: kriging, controller: "${params.local_search}",
           exact_tol: 0.01, max_cases: "${scale.face_cases}"}
  report:
    run: motorlab.stages.report_face.face_search_report
    inputs: {targets: boundary, regression: regression, random_search: search_random,
             kriging_search: search_kriging, random_inverse: random_inverse, inverse_model: inverse}
    allow_nonfinite: true
    with: {plant: "${plant}", thesis: "${params.thesis}", thesis_extra: "${params.thesis_extra}"}

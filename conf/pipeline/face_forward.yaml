# Chapter 3, table 3.1: forward kriging u -> pose with manual vs MLE correlation parameters.
name: face_forward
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
  forward:
    run: motorlab.stages.face.fit_forward
    inputs: {train: train}
    with: {learner: "${learner}"}
    foreach: {param: learner.optimizer, values: [manual, mle], labels: [manual, MLE], label: method}
  evaluation:
    run: motorlab.stages.face.evaluate_forward
    inputs: {model: forward, test: test, pose_range: point_range}
  figures:
    run: motorlab.stages.report_face.face_forward_figures
    inputs: {test: test, evaluations: evaluation, pose_range: point_range}
    gather: true
    with: {plant: "${plant}"}
  report:
    run: motorlab.stages.report_face.face_forward_table
    inputs: {results: evaluation, figures: figures}
    gather: true
    allow_nonfinite: true
    with: {thesis: "${params.thesis}"}

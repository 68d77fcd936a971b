# Chapter 4: equilibrium reaching. design -> simulate -> fit inverse -> reach -> table.
name: reaching
report: report
stages:
  train_design:
    run: stages.design.sample
    with: ["${design}", {n: "${scale.n_train}", dim: "${motorlab_actuators:${plant}}"}]
  train_data:
    run: stages.simulate.equilibria
    inputs: {design: train_design}
    with: {plant: "${plant}"}
    shard: {input: design, size: "${scale.chunk}"}
  test_targets:
    run: stages.simulate.targets
    inputs: {data: train_data}
    with: {n: "${scale.n_test}"}
  predictor:
    run: stages.fit.inverse
    inputs: {data: train_data}
    with: {learner: "${learner}"}
  reaching:
    run: stages.evaluate.reaching
    inputs: {predictor: predictor, targets: test_targets}
    with: {plant: "${plant}"}
  report:
    run: stages.report.table
    inputs: {results: reaching}

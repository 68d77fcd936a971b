# Chapter 4: equilibrium reaching. design -> simulate -> fit inverse -> reach -> table.
name: reaching
report: report
stages:
  train_design:
    run: motorlab.stages.design.sample
    with: ["${design}", {n: "${scale.n_train}", dim: "${motorlab_actuators:${plant}}"}]
  design_range:          # the box every design here draws in (design.low / design.high, auto: a pilot search)
    run: motorlab.stages.design.ranges
    with: {plant: "${plant}", design: "${motorlab_params:${design}}"}
  train_data:
    run: motorlab.stages.simulate.equilibria
    inputs: {design: train_design, bounds: design_range}
    with: {plant: "${plant}"}
    shard: {input: design, size: "${scale.chunk}"}
  diagnose:              # workspace diagnostics of the training design (the runner warns when degenerate)
    run: motorlab.stages.diagnose.workspace
    inputs: {data: train_data, bounds: design_range}
    with: {max_at_limit: "${diagnostics.max_at_limit}", min_settled: "${diagnostics.min_settled}"}
  test_targets:
    run: motorlab.stages.simulate.targets
    inputs: {data: train_data}
    with: {n: "${scale.n_test}"}
  predictor:
    run: motorlab.stages.fit.inverse
    inputs: {data: train_data}
    with: {learner: "${learner}"}
  reaching:
    run: motorlab.stages.evaluate.reaching
    inputs: {predictor: predictor, targets: test_targets}
    with: {plant: "${plant}"}
  report:
    run: motorlab.stages.report.table
    inputs: {results: reaching, diagnostics: diagnose}

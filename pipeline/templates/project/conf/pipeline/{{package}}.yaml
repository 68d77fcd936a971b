# Motorlab's reaching stages (stages.*) plus this project's report stage ({{package}}.stages.summary).
name: {{package}}
report: report
stages:
  train_design:
    run: motorlab.stages.design.sample
    with: ["${design}", {n: "${scale.n_train}", dim: "${plant._muscles_}"}]
  train_data:
    run: motorlab.stages.simulate.equilibria
    inputs: {design: train_design}
    with: {plant: "${plant}"}
    shard: {input: design, size: "${scale.chunk}"}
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
    run: {{package}}.stages.summary
    inputs: {results: reaching, data: train_data}

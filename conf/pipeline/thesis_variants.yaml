# The thesis report with variants of the same tables side by side (e.g. experiment=thesis_muscles):
# every part as in pipeline=thesis (a part may be {name, experiment, overrides}), then one report
# with report/side_by_side.csv (base variant, each other variant, the thesis) first.
name: thesis_variants
report: report
parts: ${params.parts}
stages:
  report:
    run: motorlab.stages.side_by_side.variants_report
    inputs: {tables: parts}
    gather: true
    allow_nonfinite: true
    with: {claims: "${params.claims}", thesis_times: "${params.thesis_times}", variants: "${params.variants}",
           scale: "${scale.name}", thesis_scale_claims: stages/thesis_scale_claims.json}

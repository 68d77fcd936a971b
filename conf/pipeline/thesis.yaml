# The whole thesis: every chapter experiment composed as its own part (same keys as running it
# alone, so single-table runs and the thesis share artifacts), then one report.
name: thesis
report: report
parts: ${params.parts}
stages:
  report:
    run: motorlab.stages.report.thesis_report
    inputs: {tables: parts}
    gather: true
    allow_nonfinite: true
    # scale: the report names it on every page; a smaller scale's claims are shown as indicative,
    # beside the thesis-scale verdicts read from thesis_scale_claims
    with: {claims: "${params.claims}", thesis_times: "${params.thesis_times}", scale: "${scale.name}",
           thesis_scale_claims: stages/thesis_scale_claims.json}

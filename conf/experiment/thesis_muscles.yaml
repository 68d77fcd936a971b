# @package _global_
# Chapters 4 and 5 on both finger muscle models, beside the thesis: every table with
# the MuJoCo muscles (the default) and with the thesis's own muscle model (muscles=thesis), the
# claims evaluated on each, and report/side_by_side.csv. Each part has the keys of running it
# alone (`motorlab run experiment=table_5_2 muscles=thesis`), so single-table runs are reused.
#   motorlab run experiment=thesis_muscles               # thesis scale
#   motorlab run experiment=thesis_muscles scale=quick   # minutes
defaults:
  - override /pipeline: thesis_variants
  - override /scale: thesis

name: thesis_muscles
params:
  parts:
    - table_4_1
    - table_4_2
    - table_4_3
    - table_4_4
    - table_5_1
    - table_5_2
    - {name: table_4_1_thesis_muscles, experiment: table_4_1, overrides: [muscles=thesis]}
    - {name: table_4_2_thesis_muscles, experiment: table_4_2, overrides: [muscles=thesis]}
    - {name: table_4_3_thesis_muscles, experiment: table_4_3, overrides: [muscles=thesis]}
    - {name: table_4_4_thesis_muscles, experiment: table_4_4, overrides: [muscles=thesis]}
    - {name: table_5_1_thesis_muscles, experiment: table_5_1, overrides: [muscles=thesis]}
    - {name: table_5_2_thesis_muscles, experiment: table_5_2, overrides: [muscles=thesis]}
  variants:
    - {suffix: "", column: ours_mujoco_muscles}
    - {suffix: _thesis_muscles, column: ours_thesis_muscles}
  claims:
    - {text: "k = 1 is the most accurate LSH kNN (table 4.1) — MuJoCo muscles", part: table_4_1, column: error_cm, best: "1"}
    - {text: "1-nearest-neighbour is the most accurate reaching predictor — MuJoCo muscles", part: table_4_4, column: error_cm, best: [1-NN, 1-NN (KD-tree)]}
    - {text: "1-nearest-neighbour is the fastest to query (batched, and one target per call) — MuJoCo muscles", part: table_4_4, columns: [query_time_s, query_time_single_s], best: [1-NN, 1-NN (KD-tree)]}
    - {text: "Each chapter-5 component improves 2-D tracking (average error) — MuJoCo muscles", part: table_5_1, column: avg_error_cm, chain: [passive, gain_scheduled, smoothed, variable_avm, baseline]}
    - {text: "Each chapter-5 component changes 2-D tracking as in the thesis's table (improves / worsens, average and maximum error) — MuJoCo muscles", part: table_5_1, columns: [avg_error_cm, max_error_cm], transitions: [baseline, variable_avm, smoothed, gain_scheduled, passive]}
    - {text: "Each chapter-5 component improves 3-D tracking (average error) — MuJoCo muscles", part: table_5_2, column: avg_error_cm, chain: [passive, gain_scheduled, smoothed, variable_avm, baseline]}
    - {text: "Each chapter-5 component changes 3-D tracking as in the thesis's table (improves / worsens, average and maximum error) — MuJoCo muscles", part: table_5_2, columns: [avg_error_cm, max_error_cm], transitions: [baseline, variable_avm, smoothed, gain_scheduled, passive]}
    - {text: "The full controller (passive) beats the baseline on the 2-D task (average and maximum error) — MuJoCo muscles", part: table_5_1, columns: [avg_error_cm, max_error_cm], chain: [passive, baseline]}
    - {text: "The full controller (passive) beats the baseline on the 3-D task (average and maximum error) — MuJoCo muscles", part: table_5_2, columns: [avg_error_cm, max_error_cm], chain: [passive, baseline]}
    - {text: "The full controller (passive) is the best of the five on the 3-D task — MuJoCo muscles", part: table_5_2, columns: [avg_error_cm, max_error_cm], best: passive}
    - {text: "Passive-dynamics compensation cuts the 2-D maximum error — MuJoCo muscles", part: table_5_1, column: max_error_cm, chain: [passive, gain_scheduled]}
    - {text: "k = 1 is the most accurate LSH kNN (table 4.1) — thesis muscles", part: table_4_1_thesis_muscles, column: error_cm, best: "1"}
    - {text: "1-nearest-neighbour is the most accurate reaching predictor — thesis muscles", part: table_4_4_thesis_muscles, column: error_cm, best: [1-NN, 1-NN (KD-tree)]}
    - {text: "1-nearest-neighbour is the fastest to query (batched, and one target per call) — thesis muscles", part: table_4_4_thesis_muscles, columns: [query_time_s, query_time_single_s], best: [1-NN, 1-NN (KD-tree)]}
    - {text: "Each chapter-5 component improves 2-D tracking (average error) — thesis muscles", part: table_5_1_thesis_muscles, column: avg_error_cm, chain: [passive, gain_scheduled, smoothed, variable_avm, baseline]}
    - {text: "Each chapter-5 component changes 2-D tracking as in the thesis's table (improves / worsens, average and maximum error) — thesis muscles", part: table_5_1_thesis_muscles, columns: [avg_error_cm, max_error_cm], transitions: [baseline, variable_avm, smoothed, gain_scheduled, passive]}
    - {text: "Each chapter-5 component improves 3-D tracking (average error) — thesis muscles", part: table_5_2_thesis_muscles, column: avg_error_cm, chain: [passive, gain_scheduled, smoothed, variable_avm, baseline]}
    - {text: "Each chapter-5 component changes 3-D tracking as in the thesis's table (improves / worsens, average and maximum error) — thesis muscles", part: table_5_2_thesis_muscles, columns: [avg_error_cm, max_error_cm], transitions: [baseline, variable_avm, smoothed, gain_scheduled, passive]}
    - {text: "The full controller (passive) beats the baseline on the 2-D task (average and maximum error) — thesis muscles", part: table_5_1_thesis_muscles, columns: [avg_error_cm, max_error_cm], chain: [passive, baseline]}
    - {text: "The full controller (passive) beats the baseline on the 3-D task (average and maximum error) — thesis muscles", part: table_5_2_thesis_muscles, columns: [avg_error_cm, max_error_cm], chain: [passive, baseline]}
    - {text: "The full controller (passive) is the best of the five on the 3-D task — thesis muscles", part: table_5_2_thesis_muscles, columns: [avg_error_cm, max_error_cm], best: passive}
    - {text: "Passive-dynamics compensation cuts the 2-D maximum error — thesis muscles", part: table_5_1_thesis_muscles, column: max_error_cm, chain: [passive, gain_scheduled]}
  thesis_times: {}

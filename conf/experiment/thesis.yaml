# @package _global_
# The main job: every thesis table regenerated from config into one report
# (report/index.html + report/thesis.md + figures + provenance). Default scale: the thesis's.
#   motorlab run experiment=thesis               # thesis scale
#   motorlab run experiment=thesis scale=quick   # minutes
defaults:
  - override /pipeline: thesis
  - override /scale: thesis

name: thesis
params:
  # the thesis's tables, then (beyond the thesis) tables 5.1 / 5.2 with a 2-step AVM probe
  parts: [table_3_1, table_3_2, table_4_1, table_4_2, table_4_3, table_4_4, table_5_1, table_5_2,
          table_5_1_probe, table_5_2_probe]
  claims:
    - {text: "MLE correlation parameters beat manual ones (forward kriging)", part: table_3_1,
       columns: [avg_pose_error, max_pose_error], chain: [MLE, manual]}
    - {text: "Regression + local search beats local search alone, which beats regression alone", part: table_3_2,
       column: avg_pose_error, chain: [regression + local search, local search (random starts), regression only]}
    - {text: "Kriging starts need fewer local-search iterations than random starts", part: table_3_2,
       column: iterations, chain: [regression + local search, local search (random starts)]}
    - {text: "1-nearest-neighbour is the most accurate reaching predictor", part: table_4_4,
       column: error_cm, best: [1-NN, 1-NN (KD-tree)]}
    - {text: "1-nearest-neighbour is the fastest to query (batched, and one target per call)", part: table_4_4,
       columns: [query_time_s, query_time_single_s], best: [1-NN, 1-NN (KD-tree)]}
    - {text: "Each chapter-5 component improves 2-D tracking (average error)", part: table_5_1,
       column: avg_error_cm, chain: [passive, gain_scheduled, smoothed, variable_avm, baseline]}
    - {text: "Each chapter-5 component improves 3-D tracking (average error)", part: table_5_2,
       column: avg_error_cm, chain: [passive, gain_scheduled, smoothed, variable_avm, baseline]}
    - {text: "Each chapter-5 component changes 2-D tracking as in the thesis's table 5.1 (improves / worsens, average and maximum error)",
       part: table_5_1, columns: [avg_error_cm, max_error_cm],
       transitions: [baseline, variable_avm, smoothed, gain_scheduled, passive]}
    - {text: "Each chapter-5 component changes 3-D tracking as in the thesis's table 5.2 (improves / worsens, average and maximum error)",
       part: table_5_2, columns: [avg_error_cm, max_error_cm],
       transitions: [baseline, variable_avm, smoothed, gain_scheduled, passive]}
    - {text: "The full controller (passive) beats the baseline on the 2-D task (average and maximum error)",
       part: table_5_1, columns: [avg_error_cm, max_error_cm], chain: [passive, baseline]}
    - {text: "The full controller (passive) beats the baseline on the 3-D task (average and maximum error)",
       part: table_5_2, columns: [avg_error_cm, max_error_cm], chain: [passive, baseline]}
    - {text: "The full controller (passive) is the best of the five on the 3-D task", part: table_5_2,
       columns: [avg_error_cm, max_error_cm], best: passive}
    - {text: "Passive-dynamics compensation cuts the 2-D maximum error", part: table_5_1,
       column: max_error_cm, chain: [passive, gain_scheduled]}
    - {text: "Beyond the thesis, 2-step AVM probe: each chapter-5 component improves 2-D tracking (average error)",
       part: table_5_1_probe, column: avg_error_cm, chain: [passive, gain_scheduled, smoothed, variable_avm, baseline]}
    - {text: "Beyond the thesis, 2-step AVM probe: each chapter-5 component improves 3-D tracking (average error)",
       part: table_5_2_probe, column: avg_error_cm, chain: [passive, gain_scheduled, smoothed, variable_avm, baseline]}
    - {text: "Beyond the thesis, 2-step AVM probe: the full controller beats the baseline on the 2-D task (average and maximum error)",
       part: table_5_1_probe, columns: [avg_error_cm, max_error_cm], chain: [passive, baseline]}
    - {text: "Beyond the thesis, 2-step AVM probe: the full controller beats the baseline on the 3-D task (average and maximum error)",
       part: table_5_2_probe, columns: [avg_error_cm, max_error_cm], chain: [passive, baseline]}
  thesis_times:
    "kriging build (forward, MLE)": 75 s
    "kriging prediction": 0.6 s
    "local search per boundary case": "35.68 min (random starts), 19.98 min (kriging starts)"
    "LSH table build": 2.20 s
    "neural nets (1-12 hidden)": 1,449-10,802 s each
    "random forests (10-120 trees)": 4.39-46.89 s

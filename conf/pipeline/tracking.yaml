# Chapter 5: identification -> automatic selection -> closed-loop tracking of the five controllers.
name: tracking
report: report
stages:
  train_design:          # the equilibrium pairs (shared with chapter 4 when the plant is the same)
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
  avm:
    run: motorlab.stages.identify.avm_table
    inputs: {bounds: design_range}
    with: {plant: "${plant}", n_locations: "${scale.avm_locations}", dt: "${params.dt}",
           probe_steps: "${params.avm_probe_steps}", carry_over: "${oc.select:params.ch5.carry_over,false}"}
  gains:
    run: motorlab.stages.identify.gains_table
    inputs: {avm: avm, bounds: design_range}
    with: {plant: "${plant}", n_lhs: "${scale.gains_lhs}", n_extra: "${scale.gains_extra}",
           durations_ms: "${params.durations_ms}", dt: "${params.dt}",
           model: "${oc.select:params.ch5.model,one_step}"}
  locations:
    run: motorlab.stages.identify.location_figures
    inputs: {avm: avm, gains: gains}
  step_response:        # the identified one-step models' pulse response against the plant's (figure)
    run: motorlab.stages.identify.step_response_figure
    inputs: {avm: avm}
  select_gains:
    run: motorlab.stages.tracking.select_gains
    inputs: {avm: avm, gains: gains, equilibria: train_data}
    with: {plant: "${plant}", controller: "${params.controllers.baseline}", task: "${task}",
           kp: "${params.select.kp}", kd: "${params.select.kd}", trial_laps: "${params.select.trial_laps}",
           trial_hold: "${oc.select:params.ch5.trial_hold,null}",
           extend_edges: "${oc.select:params.ch5.extend_edges,0}"}
  select_smoothing:
    run: motorlab.stages.tracking.select_smoothing
    priority: 1   # chapter 5's long chain: before shorter ready stages once the gains are chosen (in no key)
    inputs: {avm: avm, gains: gains, equilibria: train_data, selected_gains: select_gains}
    with: {plant: "${plant}", controller: "${params.controllers.smoothed}", task: "${task}",
           weights: "${oc.select:params.ch5.weights,${params.select.weights}}", trial_laps: "${params.select.trial_laps}",
           trial_hold: "${oc.select:params.ch5.trial_hold,null}",
           tolerance: "${params.select.smoothing_tolerance}"}
  select_schedule:      # level and damping of Algorithm 3's gains (+ smoothing if re-selected), per scheduled controller
    run: motorlab.stages.tracking.select_schedule
    priority: 1
    inputs: {avm: avm, gains: gains, equilibria: train_data, selected_smoothing: select_smoothing}
    with: {plant: "${plant}", task: "${task}",
           controllers: {gain_scheduled: "${params.controllers.gain_scheduled}",
                         passive: "${params.controllers.passive}"},
           gains_scale: "${params.select.gains_scale}", kd_scale: "${params.select.kd_scale}",
           weights: "${oc.select:params.ch5.schedule_weights,${params.select.weights}}", trial_laps: "${params.select.trial_laps}",
           trial_hold: "${oc.select:params.ch5.trial_hold,null}",
           reselect_weights: "${oc.select:params.ch5.reselect_weights,true}",
           ueq_k: "${oc.select:params.ch5.ueq_k,null}",
           ueq_lead: "${oc.select:params.ch5.ueq_lead,null}",
           kd_eff_min: "${oc.select:params.ch5.kd_eff_min,null}",
           kd_eff_max: "${oc.select:params.ch5.kd_eff_max_candidates,null}",
           extend_edges: "${oc.select:params.ch5.extend_edges,0}"}
  track:
    run: motorlab.stages.tracking.track
    inputs: {avm: avm, gains: gains, equilibria: train_data, selected_gains: select_gains,
             selected_smoothing: select_smoothing, selected_schedule: select_schedule}
    with: {plant: "${plant}", task: "${task}", controller: null}
    foreach:
      param: controller
      values: ["${params.controllers.baseline}", "${params.controllers.variable_avm}",
               "${params.controllers.smoothed}", "${params.controllers.gain_scheduled}",
               "${params.controllers.passive}"]
      labels: [baseline, variable_avm, smoothed, gain_scheduled, passive]
      label: controller
  track_hold:          # each controller holding still targets (the tables' hold_* columns)
    run: motorlab.stages.tracking.track
    inputs: {avm: avm, gains: gains, equilibria: train_data, selected_gains: select_gains,
             selected_smoothing: select_smoothing, selected_schedule: select_schedule}
    with: {plant: "${plant}", task: "${params.hold_task}", controller: null, mcap: false, figures: false}
    foreach:
      param: controller
      values: ["${params.controllers.baseline}", "${params.controllers.variable_avm}",
               "${params.controllers.smoothed}", "${params.controllers.gain_scheduled}",
               "${params.controllers.passive}"]
      labels: [baseline, variable_avm, smoothed, gain_scheduled, passive]
      label: controller
  report:
    run: motorlab.stages.report.tracking_table
    inputs: {results: track, locations: locations, selected_gains: select_gains,
             selected_smoothing: select_smoothing, selected_schedule: select_schedule,
             diagnostics: diagnose, hold: track_hold, models: step_response}
    gather: true
    allow_nonfinite: true
    with: {thesis: "${params.thesis}", plane: "${task.plane}"}

# @package _global_
# Where Algorithm 3 (§5.4) identifies the gains schedule: on the free finger (no tablet), as the
# thesis did for its 2-D table ("our gain-scheduling algorithm is performed without constraining
# the plant to a plane", §5.6).
#   motorlab run experiment=table_5_1 gains_plant=free
# Only the gains table moves off the tablet. Algorithm 3's R(q) then comes from an AVM table of the
# free finger too (stage avm_free), because the tablet's R has no vertical velocity to match the
# free finger's probes. The controllers keep the tablet's AVM, equilibria and trial task: the
# thesis says only the gain scheduling ran without the plane (§5.2 and §5.5 are silent on it).
# The free finger follows muscles= and copies the task plant's settling settings; its activation
# box is the same design_range.
params:
  free_finger:
    _target_: motorlab.plants.finger.Finger
    variant: free
    muscle_model: ${oc.select:plant.muscle_model,mujoco}
    speed_tol: ${plant.speed_tol}
    act_tol: ${plant.act_tol}
    hold_time: ${plant.hold_time}
    min_time: ${plant.min_time}
    max_time: ${plant.max_time}
    chunk_time: ${plant.chunk_time}
    limit_margin: ${plant.limit_margin}
    n_threads: ${plant.n_threads}
    extra_gain_activations: ${plant.extra_gain_activations}
    design_low: ${plant.design_low}
    design_high: ${plant.design_high}
pipeline:
  stages:
    avm_free:           # Algorithm 2 on the free finger: R(q) for Algorithm 3 only
      run: motorlab.stages.identify.avm_table
      inputs: {bounds: design_range}
      with: {plant: "${params.free_finger}", n_locations: "${scale.avm_locations}", dt: "${params.dt}",
             probe_steps: "${params.avm_probe_steps}", carry_over: "${oc.select:params.ch5.carry_over,false}"}
    gains:
      inputs: {avm: avm_free, bounds: design_range}
      with: {plant: "${params.free_finger}"}

# Thesis §5.4: + gain scheduling (IDW mean of the 30 nearest of the gains table, by position and velocity).
_target_: controllers.hierarchical.HierarchicalController
avm: variable
avm_k: 3
gains: scheduled
kp: 1.9          # the thesis's selected baseline gains; the pipeline's select_gains stage overrides them
kd: 7.6          # thesis convention: before x dt/2
gains_k: 30
gains_scale: 1.0    # level of Algorithm 3's gains; the select_schedule stage overrides it
kd_scale: 1.0       # extra damping on Algorithm 3's kd; select_schedule overrides it
gains_metric: standardized   # position and velocity scaled comparably in the gains lookup
passive: false
alpha: 0.984
beta: 0.014
gamma: 0.002
dt: 0.003

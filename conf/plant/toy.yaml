# Linear mass-spring-damper plant with closed-form equilibria (plants/toy.py): the tests' oracle.
_target_: motorlab.plants.toy.ToyPlant
dim: 3
n_muscles: 6
stiffness: 400.0
damping: 40.0
gain: 20.0
timestep: 0.001
settle_tol: 1.0e-5
max_time: 2.0
nan_above: null

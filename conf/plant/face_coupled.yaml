# Mid-face membrane with the thesis's difficulty (plants/face/coupled.py, README "face_coupled"):
# overlapping coupled sheets (frontalis/corrugator, orbicularis/levator), saturating activation,
# Newton stopped at a physical force residual. Same 163 nodes, 7 muscles and keys as plant=face.
_target_: motorlab.plants.face.coupled.CoupledFacePlant
shear_modulus: 1.0
lame_lambda: 2.0
fibre_stiffness: 20.0
fibre_exponent: 8.0
max_shortening: 0.4
muscle_gains: [0.8, 0.8, 1.5, 1.5, 1.5, 1.5, 1.5]
lid_tether: 0.3
saturation: 10.0
onset: 0.35
ftol: 1.0e-3
anchor_levels: 2
max_iter: 60

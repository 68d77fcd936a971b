# Quasistatic mid-face skin membrane (plants/face/): 163 nodes, 7 muscles; q = the pose (326 numbers).
_target_: motorlab.plants.face.FacePlant
shear_modulus: 1.0
lame_lambda: 2.0
fibre_stiffness: 20.0
fibre_exponent: 8.0
max_shortening: 0.4
muscle_gains: [0.8, 0.8, 1.5, 1.5, 1.5, 1.5, 1.5]
lid_tether: 0.3
anchor_levels: 3
max_iter: 60
xtol: 1.0e-10

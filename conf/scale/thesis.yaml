# The thesis's sample counts.
name: thesis
n_train: 39000
n_test: 500
chunk: 2000      # rows per cached simulate chunk
avm_locations: 154
gains_lhs: 500
gains_extra: 100
mlp_max_iter: 200   # L-BFGS iterations for the chapter-4 nets (the thesis stopped at 3 h)

# The thesis's sample counts.
name: thesis
n_train: 39000
n_test: 500
chunk: 2000      # rows per cached simulate chunk
avm_locations: 154
gains_lhs: 500
gains_extra: 100
mlp_max_iter: 200   # L-BFGS iterations for the chapter-4 nets (the thesis stopped at 3 h)
face_n_train: 350
face_n_test: 50
face_n_range: 10000   # the thesis's 500,000 take ~70 min here (50,000: 400 s); see the chapter-3 note
face_range_chunk: 5000  # range activations per cached chunk: two chunks, one per worker
face_cases: 28
face_max_iter: 300    # local-search iteration cap (a case wandering on a tie stops here)

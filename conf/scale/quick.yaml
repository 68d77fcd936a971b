# Minutes, for CI and a first look.
name: quick
n_train: 2000
n_test: 100
chunk: 2000      # rows per cached simulate chunk
avm_locations: 30     # chapter 5 AVM table (thesis: 154)
gains_lhs: 40         # chapter 5 gains table: LHS activations (thesis: 500)
gains_extra: 10       # ... plus EDC / EDC+LU activations (thesis: 100)
mlp_max_iter: 200   # L-BFGS iterations for the chapter-4 nets
face_n_train: 350     # chapter 3 maximin-LHD training points (thesis: 350)
face_n_test: 50       # chapter 3 random test points (thesis: 50)
face_n_range: 600     # random activations for the per-point range r(p_i) (thesis: 500,000)
face_cases: 4         # boundary cases searched (thesis: 28)
face_max_iter: 60     # local-search iteration cap

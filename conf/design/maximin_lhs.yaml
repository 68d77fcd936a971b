# Maximin Latin hypercube (thesis ch. 3: 350 points in 7-D, maximin criterion): best of n_starts
# random LHS, then n_iter coordinate swaps that lower the Morris-Mitchell phi_50 criterion.
# n_iter: null -> 20 n (0.35 s for 350 x 7, 0.5 s for 500 x 6).
kind: maximin_lhs
centered: false
n_starts: 5
n_iter: null

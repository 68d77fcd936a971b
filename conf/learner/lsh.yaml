# kNN over locality-sensitive hashing, as the thesis built it (§4.3): random 1-D projections
# cut into segments of width segment_width, m = 20 per table, L = 30 tables, exact distances
# among the union of the query's buckets, inverse-distance weights; fewer than k candidates ->
# exact brute-force search. segment_width is in the units of the inputs (metres). 1 cm suits a
# fingertip workspace of a few cm sampled by ~39,000 points (neighbours ~0.5 mm apart): ~100
# candidates a query, the exact answer for >99% of queries at k = 1-4, ~57% at k = 34 (then the
# k-th neighbour is a few mm away). For the k sweep use segment_width 0.02 (exact for >96% at
# k = 34, ~570 candidates). Scale it with the workspace and the data density.
_target_: motorlab.learners.lsh.LSHKNeighborsRegressor
n_neighbors: 1
n_projections: 20
n_tables: 30
segment_width: 0.01
random_state: 0

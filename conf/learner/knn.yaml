# k nearest neighbours with inverse-distance weights (thesis §4.3), exact KD-tree search.
# scikit-learn's KNeighborsRegressor already does exactly this: weights 1/d, and a query at
# distance 0 from training points takes the mean of those points' targets only (one point: the
# thesis's "û = u_nn^(1)"). Multi-output. Thesis sweep: n_neighbors = 1, 4, ..., 34 (best: 1).
_target_: sklearn.neighbors.KNeighborsRegressor
n_neighbors: 1
weights: distance
algorithm: kd_tree
leaf_size: 30

# Random forest (thesis §4.5): min node size 5 = min_samples_leaf 5; sweep n_estimators =
# 10, 20, ..., 120 (best: 100). One multi-output forest for all six activations (splits minimise
# the summed squared error); rf_per_output.yaml fits one forest per output as the thesis did.
_target_: sklearn.ensemble.RandomForestRegressor
n_estimators: 100
min_samples_leaf: 5
n_jobs: 2
random_state: 0

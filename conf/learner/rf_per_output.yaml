# The thesis's random forest literally (§4.5): one forest per activation ("regression trees
# assume a scalar output"), min node size 5, and -- MATLAB TreeBagger's regression default --
# one third of the predictors tried per split: max_features 1 of the 3 fingertip coordinates.
# Sweep with learner.estimator.n_estimators=10,20,...,120. Build time is for all six forests.
_target_: sklearn.multioutput.MultiOutputRegressor
estimator:
  _target_: sklearn.ensemble.RandomForestRegressor
  n_estimators: 100
  min_samples_leaf: 5
  max_features: 1
  n_jobs: 2
  random_state: 0

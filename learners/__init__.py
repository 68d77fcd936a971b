"""scikit-learn-compatible estimators the ecosystem lacks (config group ``learner`` ↔ this folder).

kNN with inverse-distance weights is scikit-learn's own ``KNeighborsRegressor`` (see
``conf/learner/knn.yaml``); the LSH variant of the thesis is :class:`LSHKNeighborsRegressor`.
"""
from motorlab.learners.lsh import LSHKNeighborsRegressor

__all__ = ["LSHKNeighborsRegressor"]

"""Fit stage: learn an inverse model configuration -> activation from equilibrium pairs."""
from __future__ import annotations

import time

import numpy as np
from sklearn.base import clone


def inverse(*, data: dict, learner) -> dict:
    """Fit ``learner`` (any scikit-learn regressor) on converged pairs: X = q (n, 3), y = u (n, m).

    Returns ``model`` (the fitted estimator, stored without pickle), ``build_time_s`` and ``n_train``.
    """
    ok = np.asarray(data["converged"], dtype=bool)
    X, y = np.asarray(data["q"])[ok], np.asarray(data["u"])[ok]
    if len(X) == 0:
        raise ValueError("no converged training samples to fit")
    est = clone(learner)
    t0 = time.perf_counter()
    est.fit(X, y)
    build = time.perf_counter() - t0
    return {"model": est, "build_time_s": build, "n_train": int(len(X))}

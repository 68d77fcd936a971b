"""Evaluate stage: closed-loop reaching by equilibrium control (thesis §4.2)."""
from __future__ import annotations

import time

import numpy as np

from motorlab.stages.common import null_progress


def reaching(*, predictor: dict, targets: dict, plant, repeats: int = 3, progress=null_progress) -> dict:
    """Predict an activation for each target, apply it until the plant is stable, measure the error.

    Metrics: ``error_cm`` (mean distance to target, cm), ``max_error_cm``, ``query_time_s`` (per
    target, best of ``repeats`` batched queries), ``query_time_single_s`` (one target per call),
    ``activation_size`` (mean ‖û‖₂), ``build_time_s``,
    ``unconverged`` (count of predictions that did not settle).
    """
    model = predictor["model"]
    T = np.asarray(targets["q"], dtype=float)
    best = np.inf
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        U = np.asarray(model.predict(T), dtype=float)
        best = min(best, time.perf_counter() - t0)
    U = U.reshape(len(T), -1)
    # one target per call, as a controller queries (includes the library's per-call overhead)
    k = min(20, len(T))
    t0 = time.perf_counter()
    for i in range(k):
        model.predict(T[i:i + 1])
    single = (time.perf_counter() - t0) / k
    lo, hi = plant.activation_bounds()
    U = np.clip(U, lo, hi)
    with progress(total=len(T), desc="reach") as bar:
        eq = plant.settle_batch(U)
        bar.update(len(T))
    err = np.linalg.norm(eq.q - T, axis=1) * 100.0
    metrics = {
        "error_cm": float(err.mean()), "max_error_cm": float(err.max()),
        "query_time_s": float(best / len(T)), "query_time_single_s": float(single),
        "activation_size": float(np.linalg.norm(U, axis=1).mean()),
        "build_time_s": float(predictor.get("build_time_s", float("nan"))),
        "unconverged": int(np.count_nonzero(~eq.converged)), "n_targets": int(len(T)),
    }
    return {"metrics": metrics, "error_cm": err, "u": U, "q": eq.q}

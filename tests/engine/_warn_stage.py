"""A sharded stage that warns once per chunk (tests/engine/test_progress.py)."""
from __future__ import annotations

import warnings

import numpy as np


def noisy(design: np.ndarray) -> dict[str, np.ndarray]:
    from sklearn.exceptions import ConvergenceWarning

    warnings.warn("chunk did not converge", ConvergenceWarning)
    return {"x": np.asarray(design) * 2.0}

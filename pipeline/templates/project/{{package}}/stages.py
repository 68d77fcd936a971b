"""This project's stage functions: pure functions, keyword inputs in, one value out.

The engine passes upstream stages' outputs by the names in ``inputs:`` of the pipeline config,
and config values by the names in ``with:``; it caches the result under a key that includes this
module's code (so editing it reruns exactly the stages that use it).
"""
from __future__ import annotations

import numpy as np
import pandas as pd


def summary(*, results: dict, data: dict) -> dict:
    """The report: reaching accuracy beside the size of the arm's reachable workspace.

    Parameters
    ----------
    results : the ``reaching`` stage's output (``metrics``: ``error_cm``, ``max_error_cm``, …).
    data : the simulated training set (``q`` (n, 3) equilibrium positions in m, ``converged`` (n,)).

    Returns
    -------
    ``{"table": DataFrame (one row), "metrics": dict}`` — the engine writes the table as
    ``report/<experiment>.csv|.md|.parquet``.
    """
    q = np.asarray(data["q"], dtype=float)[np.asarray(data["converged"], dtype=bool)]
    extent = (np.percentile(q, 95, axis=0) - np.percentile(q, 5, axis=0)) * 100.0
    m = results["metrics"]
    row = {"error_cm": m["error_cm"], "max_error_cm": m["max_error_cm"],
           "workspace_x_cm": float(extent[0]), "workspace_y_cm": float(extent[1]),
           "converged_fraction": float(np.mean(data["converged"]))}
    return {"table": pd.DataFrame([row]), "metrics": row}

"""Report stage: comparison tables (ours beside the thesis's) from evaluated results."""
from __future__ import annotations

from typing import Any

import pandas as pd


def _as_list(x: Any) -> list:
    return x if isinstance(x, list) else [x]


def table(*, results: Any, labels: list[dict] | None = None, columns: list[str] | None = None,
          thesis: dict | None = None, rename: dict | None = None, figures: dict | None = None) -> dict:
    """One row per result (per fan-out variant): label columns, the chosen metric columns, and the
    thesis's values as ``thesis_<column>``.

    Parameters
    ----------
    results : a result dict (with ``metrics``) or a list of them (a gathered fan-out).
    labels : one dict per result (given by the engine for gathered inputs), e.g. ``{"k": 1}``.
    columns : metric columns to keep, in order (default: all).
    thesis : ``{label value: {column: value}}`` — the thesis's reference values per row
        (a single-row table uses the key ``"all"``).
    rename : metric name -> column name.
    figures : a figure stage's output; its PNG/SVG entries are passed through to the report.
    """
    res = _as_list(results)
    labels = labels or [{} for _ in res]
    rows = []
    for lab, r in zip(labels, res):
        m = dict(r.get("metrics", {}))
        if rename:
            m = {rename.get(k, k): v for k, v in m.items()}
        row: dict[str, Any] = dict(lab)
        for c in columns or list(m):
            row[c] = m.get(c)
        ref = (thesis or {}).get(str(next(iter(lab.values()))) if lab else "all") or {}
        for c, v in ref.items():
            row[f"thesis_{c}"] = v
        rows.append(row)
    df = pd.DataFrame(rows)
    out: dict[str, Any] = {"table": df}
    for k, v in (figures or {}).items():
        if isinstance(v, (bytes, bytearray)):
            out[k] = bytes(v)
    if len(res) == 1:
        out["metrics"] = {k: v for k, v in rows[0].items() if isinstance(v, (int, float, str, bool))}
    return out


def reaching_figures(*, data: dict, results: list, labels: list[dict] | None = None,
                     targets: dict | None = None) -> dict:
    """Thesis fig. 4.3 (workspace of the training equilibria) and error vs the swept parameter."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import numpy as np

    from plants.mjcf import workspace_figure
    from stages.common import fig_to_png

    ok = np.asarray(data["converged"], dtype=bool)
    at_limit = np.asarray(data["at_limit"], dtype=bool)[ok] if "at_limit" in data else None
    out = {"workspace": workspace_figure(np.asarray(data["q"])[ok], at_limit,
                                         title=f"Training equilibria ({int(ok.sum())} converged)")}
    res = _as_list(results)
    labels = labels or [{"variant": i} for i in range(len(res))]
    name = next(iter(labels[0])) if labels and labels[0] else "variant"
    xs = [str(next(iter(lab.values()))) if lab else str(i) for i, lab in enumerate(labels)]
    err = [r["metrics"]["error_cm"] for r in res]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(range(len(xs)), err, "o-", label="Motorlab")
    ax.set_xticks(range(len(xs)), xs, rotation=30 if max(len(x) for x in xs) > 3 else 0)
    ax.set_xlabel(name)
    ax.set_ylabel("mean reaching error (cm)")
    ax.grid(alpha=0.3)
    ax.legend()
    out["error_vs_param"] = fig_to_png(fig)
    return out

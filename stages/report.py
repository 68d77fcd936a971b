"""Report stage: comparison tables (ours beside the thesis's) from evaluated results."""
from __future__ import annotations

from typing import Any

import pandas as pd


def _as_list(x: Any) -> list:
    return x if isinstance(x, list) else [x]


def table(*, results: Any, labels: list[dict] | None = None, columns: list[str] | None = None,
          thesis: dict | None = None, rename: dict | None = None) -> dict:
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
    if len(res) == 1:
        out["metrics"] = {k: v for k, v in rows[0].items() if isinstance(v, (int, float, str, bool))}
    return out

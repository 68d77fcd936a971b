"""The thesis report with variants side by side (e.g. both finger muscle models beside the thesis).

A composite whose parts run the same experiment under different overrides (``table_5_2`` and
``table_5_2_thesis_muscles``, see :func:`motorlab.pipeline.cli.app.part_spec`) gets, besides the usual thesis
report (every part, every claim), one table per metric cell: the base part's value, each
variant's, and the thesis's — ``report/side_by_side.csv`` and the first section of the page.
"""
from __future__ import annotations

from typing import Any

import pandas as pd

from motorlab.stages.report import _label_col, thesis_report


def side_by_side(parts: dict[str, pd.DataFrame], variants: list[dict]) -> pd.DataFrame:
    """One row per (table, row, metric) of each base part that has every variant.

    ``variants``: ``[{suffix: "", column: ours_mujoco}, {suffix: _thesis_muscles, column:
    ours_thesis_muscles}]`` — the part named ``<table><suffix>`` fills ``column``; the first
    variant's table names the rows, and its ``thesis_<metric>`` columns the ``thesis`` column.
    """
    if not variants or not all(isinstance(v, dict) and "column" in v for v in variants):
        raise ValueError(f"side_by_side: variants must be a non-empty list of {{suffix, column}}; got {variants!r}")
    base_suffix = str(variants[0].get("suffix", ""))
    cols = [str(v["column"]) for v in variants]
    rows: list[dict[str, Any]] = []
    others = [str(v.get("suffix", "")) for v in variants]
    for name, df in parts.items():
        if base_suffix and not name.endswith(base_suffix):
            continue
        table = name[: len(name) - len(base_suffix)] if base_suffix else name
        if any(s and s != base_suffix and name.endswith(s) for s in others):
            continue  # `name` is itself a variant (``table_5_2_thesis_muscles``)
        tabs = [parts.get(f"{table}{s}") for s in others]
        if any(t is None for t in tabs):
            continue
        lab = _label_col(df)
        keyed = [{str(r[_label_col(t)]): r for _, r in t.iterrows()} for t in tabs]
        for _, r in df.iterrows():
            label = str(r[lab])
            for metric in df.columns:
                if metric == lab or str(metric).startswith("thesis_"):
                    continue
                vals = []
                for k in keyed:
                    v = k[label].get(metric) if label in k else None
                    vals.append(pd.to_numeric(pd.Series([v]), errors="coerce").iloc[0])
                if all(pd.isna(v) for v in vals):
                    continue
                ref = r.get(f"thesis_{metric}")
                ref = pd.to_numeric(pd.Series([ref]), errors="coerce").iloc[0]
                rows.append({"table": table, "row": label, "metric": str(metric),
                             **{c: float(v) for c, v in zip(cols, vals)}, "thesis": float(ref)})
    return pd.DataFrame(rows, columns=["table", "row", "metric", *cols, "thesis"])


def variants_report(*, tables: list, labels: list[dict] | None = None, claims: list | None = None,
                    thesis_times: dict | None = None, variants: list | None = None,
                    scale: str | None = None, thesis_scale_claims: str | None = None) -> dict:
    """:func:`motorlab.stages.report.thesis_report` plus the side-by-side table (first on the page)."""
    labels = labels or [{"part": f"part{i}"} for i in range(len(tables))]
    dfs = {lab["part"]: t["table"] for lab, t in zip(labels, tables)
           if isinstance(t.get("table"), pd.DataFrame)}
    sbs = side_by_side(dfs, list(variants or []))
    out = thesis_report(tables=[{"side_by_side": sbs}, *tables],
                        labels=[{"part": "side_by_side"}, *labels],
                        claims=claims, thesis_times=thesis_times, scale=scale,
                        thesis_scale_claims=thesis_scale_claims)
    out["table_side_by_side"] = sbs
    return out

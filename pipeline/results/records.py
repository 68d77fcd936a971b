"""Job records and sweep tables: what a job leaves in the store (``runs/``, ``sweeps/<id>/``) and
the one-row-per-job comparison table built from them. Knows nothing about Hydra."""
from __future__ import annotations

import json
import logging
import re
from pathlib import Path
from typing import Any

from motorlab.pipeline.results.report_files import write_table
from motorlab.pipeline.store.store import Store

log = logging.getLogger("motorlab")

_INT = re.compile(r"^[+-]?\d+$")
_FLOAT = re.compile(r"^[+-]?(\d+\.\d*|\.\d+|\d+)([eE][+-]?\d+)?$|^[+-]?(inf|nan)$", re.IGNORECASE)


def override_value(v: str) -> Any:
    """An override's value as a table cell: numbers as numbers (``7`` → 7, ``0.01`` → 0.01),
    ``null`` as None, ``true``/``false`` as bools, anything else (a group option) as the string."""
    s = v.strip()
    if _INT.match(s):
        return int(s)
    if _FLOAT.match(s):
        return float(s)
    low = s.lower()
    if low in ("null", "none", "~"):
        return None
    if low in ("true", "false"):
        return low == "true"
    return v


def _override_map(overrides: list[str]) -> dict[str, str]:
    out = {}
    for o in overrides:
        k, _, v = o.partition("=")
        out[k.lstrip("+~")] = v
    return out


def sweep_table(records: list[dict[str, Any]]):
    """One row per job: the swept override keys (numeric columns where every value is a number),
    status, and the job's metrics."""
    import pandas as pd

    maps = [_override_map(r.get("overrides", [])) for r in records]
    keys = sorted({k for m in maps for k in m})
    swept = [k for k in keys if len({m.get(k) for m in maps}) > 1] or keys
    typed = {}   # a swept column is numeric when every job's value is a number (or null)
    for k in swept:
        vals = [override_value(m[k]) if k in m else None for m in maps]
        typed[k] = not any(isinstance(v, str) for v in vals)
    rows = []
    for r, m in sorted(zip(records, maps), key=lambda rm: rm[0].get("job", 0)):
        row: dict[str, Any] = {"job": r.get("job", 0)}
        row.update({k: (override_value(m[k]) if k in m else None) if typed[k] else m.get(k) for k in swept})
        row["status"] = r.get("status", "?")
        for k, v in (r.get("metrics") or {}).items():
            if isinstance(v, (int, float, str, bool)) or v is None:
                row[k] = v
        if r.get("status") != "ok":
            row["error"] = r.get("error", "")
        rows.append(row)
    return pd.DataFrame(rows)


def sweep_records(store: Store, sweep_id: str) -> list[dict[str, Any]]:
    d = store.root / "sweeps" / sweep_id
    recs = []
    for f in sorted(d.glob("*.json")) if d.is_dir() else []:
        try:
            recs.append(json.loads(f.read_text()))
        except (OSError, ValueError):
            continue
    return recs


def finish_sweep(sweep_dir: Path, store: Store, expected_jobs: int | None = None) -> tuple[Any, list[dict]]:
    """Build report/<experiment>.{parquet,csv,md} under the sweep dir from the store's job records."""
    recs = sweep_records(store, sweep_dir.name)
    if not recs:
        return None, []
    df = sweep_table(recs)
    name = recs[0].get("experiment", "sweep")
    write_table(df, sweep_dir / "report", name)
    try:
        write_sweep_figure(df, recs, sweep_dir / "report", str(name))
    except Exception as e:   # a figure never fails a finished sweep
        log.warning("sweep figure not drawn: %s: %s", type(e).__name__, e)
    failed = [r for r in recs if r.get("status") != "ok"]
    return df, failed


def swept_params(df) -> list[str]:
    """The swept-parameter columns of a sweep table (between ``job`` and ``status``)."""
    cols = [str(c) for c in df.columns]
    if "status" not in cols:
        return []
    return [c for c in cols[1:cols.index("status")]]


def write_sweep_figure(df, recs: list[dict[str, Any]], report_dir: Path, name: str) -> Path | None:
    """``figures/<name>_sweep.png`` beside the sweep table (the objective, else the first metric,
    against each swept parameter, one point per job; the optimisation history when the jobs have
    an objective), embedded in ``<name>.md`` and ``index.html``."""
    import html

    from motorlab.pipeline.results.figures import sweep_figure, sweep_metric

    objective = next((r.get("objective_metric") for r in recs if r.get("objective_metric")), None)
    metric = sweep_metric(df, objective)
    params = swept_params(df)
    if metric is None or not params:
        return None
    history = any(isinstance(r.get("objective"), (int, float)) for r in recs)
    png, n = sweep_figure(df, params, metric, history=history, title=f"{name}: {metric}, {len(df)} jobs")
    fig = report_dir / "figures" / f"{name}_sweep.png"
    fig.parent.mkdir(parents=True, exist_ok=True)
    fig.write_bytes(png)
    cap = (f"{metric} against {', '.join(params)}: one point per job ({n} of {len(df)} with a value)"
           + ("; right: the optimisation history (value per job, best so far)" if history else ""))
    md = report_dir / f"{name}.md"
    md.write_text(md.read_text() + f"\n![{cap}](figures/{fig.name})\n\n*{cap}*\n")
    table = df.to_html(index=False, na_rep="", float_format=lambda v: f"{v:.6g}")
    (report_dir / "index.html").write_text(
        f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>Sweep: {html.escape(name)}"
        f"</title></head><body><h1>Sweep: {html.escape(name)} ({len(df)} jobs)</h1>"
        f"<div style='overflow-x:auto'>{table}</div><figure><img src='figures/{fig.name}' "
        f"alt='{html.escape(cap)}' style='max-width:100%'><figcaption>{html.escape(cap)}</figcaption>"
        f"</figure></body></html>\n")
    return fig

"""Report stage: comparison tables (ours beside the thesis's) from evaluated results."""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd


def _as_list(x: Any) -> list:
    return x if isinstance(x, list) else [x]


def _add_diagnostics(out: dict[str, Any], diagnostics: dict | None) -> None:
    """The ``diagnose`` stage's table (``table_diagnostics``) and notes into a report part (beside
    the table, never in it: the table's CSV is unchanged)."""
    if not diagnostics:
        return
    if isinstance(diagnostics.get("table"), pd.DataFrame):
        out["table_diagnostics"] = diagnostics["table"]
    notes = [str(n) for n in (diagnostics.get("notes") or [])]
    if notes:
        prev = out.get("notes") or []
        out["notes"] = (prev if isinstance(prev, list) else [str(prev)]) + notes


def table(*, results: Any, labels: list[dict] | None = None, columns: list[str] | None = None,
          thesis: dict | None = None, rename: dict | None = None, figures: dict | None = None,
          diagnostics: dict | None = None) -> dict:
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
    diagnostics : the ``diagnose`` stage's output: its table (``table_diagnostics``) and notes.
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
    tr = transitions(df, CH5_CHAIN, ["avg_error_cm", "max_error_cm"]) if len(df) else None
    if tr:
        out["table_transitions"] = pd.DataFrame(tr)
    for k, v in (figures or {}).items():
        if isinstance(v, (bytes, bytearray)):
            out[k] = bytes(v)
    if len(res) == 1:
        out["metrics"] = {k: v for k, v in rows[0].items() if isinstance(v, (int, float, str, bool))}
    _add_diagnostics(out, diagnostics)
    return out


def reaching_figures(*, data: dict, results: list, labels: list[dict] | None = None,
                     targets: dict | None = None) -> dict:
    """Thesis fig. 4.3 (workspace of the training equilibria) and error vs the swept parameter."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import numpy as np

    from motorlab.stages.common import fig_to_png, workspace_figure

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


# -- the thesis report --------------------------------------------------------------------------
def _label_col(df: pd.DataFrame) -> str:
    return str(df.columns[0])


def with_differences(df: pd.DataFrame) -> pd.DataFrame:
    """Insert ``diff_<col>`` = ours − thesis after each column that has a ``thesis_<col>``."""
    out = df.copy()
    for c in list(df.columns):
        t = f"thesis_{c}"
        if t in df.columns:
            ours = pd.to_numeric(df[c], errors="coerce")
            ref = pd.to_numeric(df[t], errors="coerce")
            out[f"diff_{c}"] = ours - ref
    return out


def check_claim(claim: dict, tables: dict[str, pd.DataFrame]) -> dict:
    """Evaluate one qualitative claim on our tables.

    ``{"text", "part", "column", "chain": [labels]}`` holds when the column strictly increases
    along the chain of row labels; ``{"best": label}`` holds when that row has the minimum;
    ``"columns"`` (a list) checks each column.
    """
    part = claim["part"]
    df = tables.get(part)
    res = {"claim": claim["text"], "part": part}
    if df is None or df.empty:
        return {**res, "holds": None, "detail": f"{part} not in this run"}
    lab = _label_col(df)
    cols = claim.get("columns") or [claim["column"]]
    details, ok = [], True
    if "transitions" in claim:
        # each step of the chain improves or worsens as it does in the thesis's own
        # table (the thesis_<col> columns) — not a stricter pattern than the thesis's
        rows = transitions(df, [str(x) for x in claim["transitions"]], cols)
        if rows is None:
            return {**res, "holds": None, "detail": "rows or thesis columns missing"}
        for r in rows:
            ok &= bool(r["match"])
        details = [f"{r['metric']}: {r['from']}→{r['to']} ours {r['ours']}"
                   f"{'' if r['match'] else ' (thesis ' + r['thesis'] + ')'}" for r in rows]
        return {**res, "holds": bool(ok), "detail": "; ".join(details)}
    for col in cols:
        vals = {str(k): float(v) for k, v in zip(df[lab], pd.to_numeric(df[col], errors="coerce"))}
        if "chain" in claim:
            chain = [str(x) for x in claim["chain"]]
            missing = [c for c in chain if c not in vals]
            if missing:
                return {**res, "holds": None, "detail": f"rows {missing} missing"}
            steps = []
            for a, b in zip(chain, chain[1:]):
                good = vals[a] < vals[b]
                ok &= good
                steps.append(f"{a} {vals[a]:.4g} {'<' if good else '≥'} {b} {vals[b]:.4g}")
            details.append(f"{col}: " + "; ".join(steps))
        else:
            bests = [str(b) for b in (claim["best"] if isinstance(claim["best"], list) else [claim["best"]])]
            if not any(b in vals for b in bests):
                return {**res, "holds": None, "detail": f"rows {bests} missing"}
            winner = min(vals, key=vals.get)
            good = winner in bests
            ok &= good
            details.append(f"{col}: lowest is {winner} ({vals[winner]:.4g})" + ("" if good else "; " + ", ".join(
                f"{b} has {vals[b]:.4g}" for b in bests if b in vals)))
    return {**res, "holds": bool(ok), "detail": " | ".join(details)}


def transitions(df: pd.DataFrame, chain: list[str], columns: list[str]) -> list[dict] | None:
    """Each step a → b of ``chain`` (row labels) per column: whether our value ``improves``
    (falls) or ``worsens`` (rises), the thesis's direction (from ``thesis_<column>``), and
    whether they match. None when a row or a thesis column is missing."""
    lab = _label_col(df)
    out = []
    for col in columns:
        if col not in df.columns or f"thesis_{col}" not in df.columns:
            return None
        ours = dict(zip(df[lab].astype(str), pd.to_numeric(df[col], errors="coerce")))
        ref = dict(zip(df[lab].astype(str), pd.to_numeric(df[f"thesis_{col}"], errors="coerce")))
        if any(c not in ours for c in chain):
            return None
        for a, b in zip(chain, chain[1:]):
            do = "improves" if ours[b] < ours[a] else "worsens"
            dt = "improves" if ref[b] < ref[a] else "worsens"
            out.append({"metric": col, "from": a, "to": b, "ours": do, "thesis": dt,
                        "match": do == dt, "ours_from": float(ours[a]), "ours_to": float(ours[b]),
                        "thesis_from": float(ref[a]), "thesis_to": float(ref[b])})
    return out


#: The chapter-5 chain of components (tables 5.1 / 5.2 rows, in the thesis's order).
CH5_CHAIN = ["baseline", "variable_avm", "smoothed", "gain_scheduled", "passive"]


_FIGURES = {  # figure key (or suffix after a controller name) -> what it shows
    "trajectory": "fingertip path against the target, controller {c}",
    "hold_activations": "muscle activations while holding still targets (held parts shaded), controller {c}",
    "step_response": "identified one-step model's velocity response to a one-step pulse against the plant's",
    "activations": "muscle activations over the task, controller {c}",
    "gains_polar": "scheduled K_P / K_D gains around the circle (polar), controller {c}",
    "avm_locations": "configurations of the AVM table's entries",
    "gains_locations": "configurations of the gains table's entries",
    "workspace": "workspace of the training equilibria (thesis fig. 4.3)",
    "error_vs_param": "mean reaching error against the swept parameter",
    "face_mesh": "face mesh and muscle regions (thesis fig. 3.1)",
    "moving_points": "points that move, by range (thesis fig. 3.3)",
    "forward": "test pose against the forward prediction, method {c} (thesis fig. 3.4)",
    "boundary_regression": "a boundary case, regression only (thesis fig. 3.5)",
    "boundary_regression_local_search": "the same boundary case, regression + local search (thesis fig. 3.5)",
    "local_search_history": "local-search history of a boundary case (thesis fig. 3.6)",
}


def part_title(part: str) -> str:
    title = re.sub(r"^table_(\d+)_(\d+)", r"Table \1.\2", part).replace("_", " ")
    return title[:1].upper() + title[1:]


def figure_caption(part: str, key: str) -> str:
    """What a report figure shows, named by its table and (chapter 5) controller or (chapter 3)
    method, e.g. ``Table 5.1: fingertip path against the target, controller passive.``"""
    title = part_title(part)
    if key in _FIGURES:
        return f"{title}: {_FIGURES[key]}."
    for suf in ("hold_activations", "trajectory", "activations", "gains_polar"):
        if key.endswith("_" + suf):
            return f"{title}: {_FIGURES[suf].format(c=key[:-len(suf) - 1])}."
    if key.startswith("forward_"):
        return f"{title}: {_FIGURES['forward'].format(c=key[8:])}."
    return f"{title}: {key.replace('_', ' ')}."


def _cell(v: Any) -> dict:
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return {"value": "—", "text": False}
    if isinstance(v, (float, np.floating)):
        return {"value": f"{float(v):.4g}", "text": False}
    if isinstance(v, (bool, np.bool_, int, np.integer)):
        return {"value": str(v), "text": False}
    return {"value": str(v), "text": True}


def table_data(df: pd.DataFrame, *, heading: str = "", collapsed: bool = False, caption: str = "") -> dict:
    """A table as template data: column names and formatted cells (floats to 4 significant
    digits, missing as —; text cells left-aligned)."""
    rows = [[_cell(v) for v in r] for r in df.itertuples(index=False, name=None)]
    return {"columns": [str(c) for c in df.columns], "rows": rows, "heading": heading,
            "collapsed": collapsed, "caption": caption or heading}


COLLAPSE_ROWS = 15  # tables longer than this (and every selection table) start collapsed


def render_html(data: dict) -> str:
    """The report page from :mod:`motorlab.stages.templates` ``thesis_report.html.j2`` (autoescaped)."""
    from jinja2 import Environment, PackageLoader, select_autoescape

    env = Environment(loader=PackageLoader("motorlab.stages", "templates"), autoescape=select_autoescape(["html", "j2"]),
                      keep_trailing_newline=True)
    return env.get_template("thesis_report.html.j2").render(**data)


#: the claims' verdicts at thesis scale (from the README's last thesis-scale run), shown beside
#: a smaller scale's verdicts, which are indicative only
THESIS_SCALE_CLAIMS = Path(__file__).with_name("thesis_scale_claims.json")


def scale_framing(scale: str | None) -> dict[str, str]:
    """How a report names its scale: ``title`` (appended to every title and caption) and
    ``note`` (one sentence under the title). Thesis scale (or unknown) adds nothing."""
    if not scale or scale == "thesis":
        return {"title": " (thesis scale)" if scale else "", "note": "", "indicative": ""}
    return {"title": f" ({scale} scale, indicative)",
            "note": (f"Scale {scale!r}: fewer samples than the thesis, for a first look. Its numbers "
                     "and verdicts are indicative only; `scale=thesis` gives the thesis-scale run "
                     "(verdicts of the last one are shown beside each claim)."),
            "indicative": "indicative"}


def _thesis_scale_verdicts(path: str | None) -> dict[str, dict]:
    import json

    p = Path(path) if path else THESIS_SCALE_CLAIMS
    if not p.is_absolute():   # relative to the package root (the checkout, or the installed tree)
        p = Path(__file__).resolve().parents[1] / p
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return {str(k): v for k, v in (data.get("claims") or {}).items() if isinstance(v, dict)}


def _claim_rows(checked: list[dict], scale: str | None, verdicts: dict[str, dict]) -> list[dict]:
    frame = scale_framing(scale)
    rows = []
    for c in checked:
        word = {True: "yes", False: "no", None: "not run"}[c["holds"]]
        if frame["indicative"] and c["holds"] is not None:
            word += f" ({frame['indicative']})"
        ref = verdicts.get(c["claim"], {}).get("holds") if frame["indicative"] else None
        at_thesis = {True: "yes", False: "no"}.get(ref, "not known") if frame["indicative"] else ""
        c.update(scale=scale or "", indicative=bool(frame["indicative"]),
                 thesis_scale_holds=ref if isinstance(ref, bool) else None)
        cls = {True: "holds", False: "fails", None: ""}[c["holds"]]
        rows.append({"claim": c["claim"], "part": c["part"], "word": word, "css": cls,
                     "detail": c["detail"], "thesis_scale": at_thesis})
    return rows


def thesis_report(*, tables: list, labels: list[dict] | None = None, claims: list | None = None,
                  thesis_times: dict | None = None, scale: str | None = None,
                  thesis_scale_claims: str | None = None) -> dict:
    """One report for all thesis tables: ours, the thesis's, the difference; claims; figures.

    Writes ``files`` (``index.html`` from the Jinja2 template ``stages/templates/
    thesis_report.html.j2``, ``thesis.md``), every part's figures (``<part>__<fig>``), and a long
    ``table`` (part, row, metric, ours, thesis, diff). The engine's provenance (keys, timings,
    versions) is filled in by the runner at the ``<!--PROVENANCE-->`` mark, each part's stage
    graph at ``<!--GRAPH:<part>-->``.
    """
    labels = labels or [{"part": f"part{i}"} for i in range(len(tables))]
    parts = {lab["part"]: t for lab, t in zip(labels, tables)}
    dfs = {p: t["table"] for p, t in parts.items() if isinstance(t.get("table"), pd.DataFrame)}
    out: dict[str, Any] = {}
    long_rows = []
    frame = scale_framing(scale)
    md = [f"# Thesis reproduction (Bradley 2015){frame['title']}", "",
          "Ours beside the thesis's values (`thesis_*`) and the difference (`diff_*` = ours − thesis).", ""]
    md += [frame["note"], ""] if frame["note"] else []
    checked = [check_claim(c, dfs) for c in (claims or [])]
    claim_rows = _claim_rows(checked, scale, _thesis_scale_verdicts(thesis_scale_claims))
    ref_col = bool(frame["indicative"])
    md += _claims_markdown(claim_rows, frame["title"], ref_col)
    page_parts = []
    for part, t in parts.items():
        title = part_title(part) + frame["title"]
        md += [f"## {part}{frame['title']}", ""]
        notes: list[str] = []
        ptables, table_md, rows = _part_tables(part, t, title, scale)
        md += table_md
        long_rows += rows
        pfigs, rollouts, fig_md = _part_figures(part, t, out)
        md += fig_md
        for k, v in t.items():
            if k == "notes" and isinstance(v, (list, str)):
                notes = [str(n) for n in (v if isinstance(v, list) else [v])]
                md += [f"- {n}" for n in notes]
        md += ["", f"<!--GRAPH:{part}-->", ""]
        page_parts.append({"id": part, "title": title, "tables": ptables, "figures": pfigs,
                           "rollouts": rollouts, "notes": notes, "graph_slot": f"<!--GRAPH:{part}-->"})
    if thesis_times:
        md += ["## Compute time", "", "The thesis's reported times:", ""] + [f"- {k}: {v}" for k, v in thesis_times.items()] + [""]
    md.append("<!--PROVENANCE-->")
    page = render_html({"parts": page_parts, "claims": claim_rows, "scale_title": frame["title"],
                        "scale_note": frame["note"], "claims_ref": ref_col,
                        "thesis_times": {str(k): str(v) for k, v in (thesis_times or {}).items()}})
    out["files"] = {"index.html": page, "thesis.md": "\n".join(md) + "\n"}
    out["table"] = pd.DataFrame(long_rows, columns=["part", "row", "metric", "ours", "thesis", "diff", "scale"])
    out["claims"] = [{k: v for k, v in c.items()} for c in checked]
    return out


def _claims_markdown(claim_rows: list[dict], title: str, ref_col: bool) -> list[str]:
    """The claims section of ``thesis.md`` (a column "at thesis scale" when ``ref_col``)."""
    md = [f"## Claims of the thesis{title}", "",
          "| claim | table | holds here |" + (" at thesis scale |" if ref_col else "") + " detail |",
          "|---|---|---|" + ("---|" if ref_col else "") + "---|"]
    for r in claim_rows:
        md.append(f"| {r['claim']} | {r['part']} | {r['word']} |"
                  + (f" {r['thesis_scale']} |" if ref_col else "") + f" {r['detail']} |")
    md.append("")
    return md


def _part_tables(part: str, t: dict, title: str, scale: str | None
                 ) -> tuple[list[dict], list[str], list[dict]]:
    """A part's tables: for the page (with differences), for ``thesis.md``, and the main
    table's rows of the long ``thesis.csv``."""
    ptables, md, long_rows = [], [], []
    for k, v in t.items():
        if isinstance(v, pd.DataFrame):
            d = with_differences(v)
            collapsed = k != "table" and ("selection" in k or len(d) > COLLAPSE_ROWS)
            ptables.append(table_data(d, heading="" if k == "table" else k, collapsed=collapsed,
                                      caption=f"{title}: {k.replace('table_', '').replace('_', ' ')}"))
            md.append(d.to_markdown(index=False, floatfmt=".4g") if _has_tabulate() else d.to_csv(index=False))
            md.append("")
            if k == "table":
                long_rows += _long_rows(part, v, scale)
    return ptables, md, long_rows


def _long_rows(part: str, v: pd.DataFrame, scale: str | None) -> list[dict]:
    """One row per numeric cell of a part's table: part, row, metric, ours, thesis, diff, scale."""
    rows = []
    lab = _label_col(v)
    for _, row in v.iterrows():
        for c in v.columns:
            if c == lab or str(c).startswith("thesis_"):
                continue
            val = pd.to_numeric(pd.Series([row[c]]), errors="coerce").iloc[0]
            if pd.isna(val):
                continue
            ref = row.get(f"thesis_{c}")
            ref = float(ref) if ref is not None and not pd.isna(ref) else float("nan")
            rows.append({"part": part, "row": str(row[lab]), "metric": str(c),
                         "ours": float(val), "thesis": ref, "diff": float(val) - ref,
                         "scale": scale or ""})
    return rows


def _part_figures(part: str, t: dict, out: dict[str, Any]) -> tuple[list[dict], list[dict], list[str]]:
    """A part's figures (``out[<part>__<name>]``): images for the page, MCAP rollouts, and the
    image lines of ``thesis.md``."""
    pfigs, rollouts, md = [], [], []
    for k, v in t.items():
        if not isinstance(v, (bytes, bytearray)):
            continue
        name = f"{part}__{k}"
        out[name] = bytes(v)
        if v[:5] == b"\x89MCAP":
            rollouts.append({"href": f"rollouts/{name}.mcap", "name": k})
            continue
        ext = "png" if v[:4] == b"\x89PNG" else "svg"
        pfigs.append({"src": f"figures/{name}.{ext}", "alt": f"{part}: {k}", "caption": figure_caption(part, k)})
        md.append(f"![{figure_caption(part, k)}](figures/{name}.{ext})")
    return pfigs, rollouts, md


def _has_tabulate() -> bool:
    import importlib.util

    return importlib.util.find_spec("tabulate") is not None


def _safe(name: Any) -> str:
    """A label as a file-name stem: runs of non-word characters → "_"."""
    return re.sub(r"\W+", "_", str(name)).strip("_")


#: Hold-task metrics added to the chapter-5 tables as ``hold_<metric>`` columns.
HOLD_COLUMNS = {"avg_error_cm": "hold_error_cm", "max_error_cm": "hold_max_error_cm",
                "smoothness": "hold_smoothness", "activation_std": "hold_activation_std"}


def hold_activation_figure(rec: dict, title: str = "") -> bytes:
    """Activations while holding the still targets (held stretches shaded): chatter shows as
    fast switching inside the shaded parts."""
    import matplotlib.pyplot as plt

    from motorlab.stages.common import fig_to_png

    t = np.asarray(rec["t"])
    U = np.asarray(rec["activation"])
    sc = np.asarray(rec["scored"], bool)
    fig, ax = plt.subplots(figsize=(7, 3))
    edges = np.flatnonzero(np.diff(np.r_[0, sc.astype(np.int8), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        ax.axvspan(t[a], t[min(b, len(t)) - 1], color="0.92", lw=0)
    names = (rec.get("info") or {}).get("muscles") or [f"u{i}" for i in range(U.shape[1])]
    for i, name in enumerate(names):
        ax.plot(t, U[:, i], lw=0.8, label=name)
    m = rec.get("metrics") or {}
    ax.set_title(f"{title} hold: error {m.get('avg_error_cm', float('nan')):.4f} cm, "
                 f"|Δu| {m.get('smoothness', float('nan')):.3f}/step, "
                 f"std {m.get('activation_std') or float('nan'):.3f}", fontsize=9)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("activation")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(loc="upper right", fontsize=7, ncol=3)
    return fig_to_png(fig)


#: The chapter-5 table's columns (``activation_std`` and the ``hold_*`` columns of the hold task).
TRACKING_COLUMNS = ["avg_error_cm", "max_error_cm", "smoothness", "mean_activation",
                    "real_time_factor", "diverged"]


def tracking_table(*, results: list, labels: list[dict] | None = None, locations: dict | None = None,
                   selected_gains: dict | None = None, selected_smoothing: dict | None = None,
                   selected_schedule: dict | None = None,
                   thesis: dict | None = None, plane: str = "q1q2",
                   diagnostics: dict | None = None, hold: list | None = None,
                   models: dict | None = None) -> dict:
    """Tables 5.1 / 5.2: one row per controller, figures, MCAP rollouts, the automatic choices.

    ``hold`` (the ``track_hold`` fan-out, one result per controller in the same order): the
    hold task's error and chatter as ``hold_*`` columns (:data:`HOLD_COLUMNS`) and a figure of
    the held activations per controller (``<controller>_hold_activations``). The circle's own
    chatter is ``smoothness`` (mean |Δu| per step) and ``activation_std``.
    """
    base = table(results=results, labels=labels,
                 columns=TRACKING_COLUMNS + ["activation_std"], thesis=thesis)
    df = base["table"]
    res = _as_list(results)
    labels = labels or [{"controller": str(i)} for i in range(len(res))]
    if hold:
        hres = _as_list(hold)
        for src, col in HOLD_COLUMNS.items():
            vals = [(h.get("metrics") or {}).get(src) for h in hres]
            df.insert(len(df.columns) - sum(c.startswith("thesis_") for c in df.columns), col,
                      vals + [None] * (len(df) - len(vals)))
    out: dict[str, Any] = {"table": df}
    tr = transitions(df, CH5_CHAIN, ["avg_error_cm", "max_error_cm"]) if len(df) else None
    if tr:
        out["table_transitions"] = pd.DataFrame(tr)
    # one flat record per run (what a sweep's comparison table shows): <controller>_<metric>
    flat: dict[str, Any] = {}
    out["metrics"] = flat
    for lab, r in zip(labels, res):
        name = _safe(next(iter(lab.values())))
        for k in ("avg_error_cm", "max_error_cm", "smoothness"):
            v = (r.get("metrics") or {}).get(k)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                flat[f"{name}_{k}"] = float(v)
        for k in ("fig_trajectory", "fig_activations", "fig_gains_polar"):
            if isinstance(r.get(k), (bytes, bytearray)):
                out[f"{name}_{k[4:]}"] = r[k]
        if isinstance(r.get("mcap"), (bytes, bytearray)):
            out[f"{name}_rollout"] = r["mcap"]
    for lab, h in zip(labels, _as_list(hold) if hold else []):
        name = _safe(next(iter(lab.values())))
        if "activation" in h and "t" in h:
            out[f"{name}_hold_activations"] = hold_activation_figure(h, title=name)
        v = (h.get("metrics") or {}).get("avg_error_cm")
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            flat[f"{name}_hold_error_cm"] = float(v)
    for k, v in (models or {}).items():
        if isinstance(v, (bytes, bytearray)):
            out[k[4:] if k.startswith("fig_") else k] = v
    for k, v in (locations or {}).items():
        if isinstance(v, (bytes, bytearray)):
            out[k[4:] if k.startswith("fig_") else k] = v
    out["notes"] = _selection_notes(out, selected_gains, selected_smoothing, selected_schedule)
    _add_diagnostics(out, diagnostics)
    return out


def _selection_notes(out: dict[str, Any], selected_gains: dict | None, selected_smoothing: dict | None,
                     selected_schedule: dict | None) -> list[str]:
    """The report's notes on the automatic choices of chapter 5 (their tables added to ``out``),
    then every selected value on the edge of its grid."""
    notes = []
    if selected_gains:
        b = selected_gains.get("best", {})
        notes.append(f"Automatic gain selection (§5.1.1) chose kp={b.get('kp')}, kd={b.get('kd')} "
                     f"(kd before ×Δt/2) from {len(selected_gains.get('table', []))} candidates; "
                     "the thesis chose kp=1.9, kd=7.6.")
        if isinstance(selected_gains.get("table"), pd.DataFrame):
            out["table_gain_selection"] = selected_gains["table"]
    if selected_smoothing:
        b = selected_smoothing.get("best", {})
        notes.append(f"Automatic smoothing selection (§5.3.1) chose α={b.get('alpha')}, β={b.get('beta')}, "
                     f"γ={b.get('gamma')}; the thesis chose 0.984, 0.014, 0.002.")
        if isinstance(selected_smoothing.get("table"), pd.DataFrame):
            out["table_smoothing_selection"] = selected_smoothing["table"]
    if selected_schedule:
        choices = selected_schedule.get("choices") or {"controller": selected_schedule.get("best", {})}
        for label, b in choices.items():
            w = (f"; with it α={b['alpha']}, β={b['beta']}, γ={b['gamma']}" if "alpha" in b else "")
            notes.append(f"Automatic schedule selection for {label} chose "
                         f"gains_scale={b.get('gains_scale')}, kd_scale={b.get('kd_scale')} "
                         f"(applied gains = gains_scale × Algorithm 3's kp, gains_scale × kd_scale "
                         f"× its kd; 1, 1 = Algorithm 3 as is){w}.")
        if isinstance(selected_schedule.get("table"), pd.DataFrame):
            out["table_schedule_selection"] = selected_schedule["table"]
    notes += _grid_edge_notes(selected_gains, selected_schedule)
    return notes


def _grid_edge_notes(selected_gains: dict | None, selected_schedule: dict | None) -> list[str]:
    """A selected value on the edge of its grid is reported (and was extended, if asked)."""
    notes: list[str] = []
    for what, sel in (("gain selection", selected_gains), ("schedule selection", selected_schedule)):
        if not sel:
            continue
        edges = sel.get("edges") or {}
        ext = sel.get("extended") or {}
        per = edges if what == "gain selection" else edges
        items = ({"": per} if what == "gain selection" else per).items()
        for label, e in items:
            if not isinstance(e, dict):
                continue
            x = ext if what == "gain selection" else ext.get(label, {})
            for axis, side in e.items():
                more = f" after extending it by {x[axis]}" if x.get(axis) else ""
                notes.append(f"Grid edge: the {what}{' for ' + label if label else ''} chose "
                             f"{axis} at the {side} end of its grid{more}; the optimum may lie "
                             "beyond it.")
            for axis, vals in x.items():
                if axis not in e:
                    notes.append(f"Grid extended: the {what}{' for ' + label if label else ''} "
                                 f"added {axis} = {vals} beyond the grid's edge and settled inside it.")
    return notes

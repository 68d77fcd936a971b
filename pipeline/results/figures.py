"""Figures the results layer draws itself, with matplotlib only (no Graphviz):

* :func:`sweep_figure`: a sweep table's objective (or a chosen metric) against each swept
  parameter, one point per job, plus the optimisation history (value per job in order and the
  best so far; for an Optuna study, its trials) when the jobs have an objective;
* :func:`graph_png`: a stage graph as a layered drawing (sources left, each stage one box,
  cached green / computed now orange)."""
from __future__ import annotations

import io
import math
from functools import lru_cache
from typing import Any, Iterable

NON_PARAMS = {"job", "status", "error", "objective"}
#: stage-graph drawings kept in the per-user cache (:func:`graph_png`)
KEEP_DRAWINGS = 500


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _png(fig, metadata: dict[str, str] | None = None) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight", metadata=metadata)
    _pyplot().close(fig)
    return buf.getvalue()


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))


def sweep_metric(df, objective: str | None = None) -> str | None:
    """The column a sweep figure plots: ``objective`` (the sweep's objective metric) when the table
    has it, else the first numeric metric column."""
    if objective and objective in df.columns:
        return objective
    for c in df.columns:
        if c in NON_PARAMS:
            continue
        vals = list(df[c])
        if vals and all(_finite(v) or v is None or (isinstance(v, float) and v != v) for v in vals) \
                and any(_finite(v) for v in vals):
            return str(c)
    return None


def sweep_figure(df, params: list[str], metric: str, *, history: bool = False,
                 title: str = "") -> tuple[bytes, int]:
    """One panel per swept parameter (``metric`` against it; a non-numeric parameter on a
    categorical axis) and, with ``history``, the optimisation history. Returns the PNG and the
    number of points drawn per panel (jobs with a finite ``metric``)."""
    plt = _pyplot()
    ok = df[[_finite(v) for v in df[metric]]] if metric in df.columns else df.iloc[0:0]
    panels = list(params) + (["__history__"] if history else [])
    drawn: dict[str, int] = {}
    fig, axes = plt.subplots(1, max(1, len(panels)), figsize=(4.2 * max(1, len(panels)), 3.4),
                             squeeze=False)
    for ax, p in zip(axes[0], panels):
        if p == "__history__":
            ys = [float(v) for v in ok[metric]]
            xs = list(ok["job"]) if "job" in ok.columns else list(range(len(ys)))
            best = [min(ys[:i + 1]) for i in range(len(ys))]
            ax.plot(xs, ys, "o", label=metric)
            ax.step(xs, best, where="post", color="C3", label="best so far")
            ax.set_xlabel("job (trial)")
            ax.set_title("optimisation history")
            ax.legend(fontsize=8)
            drawn["history"] = len(ys)
        else:
            xs = list(ok[p])
            numeric = all(_finite(x) for x in xs)
            if numeric:
                ax.plot([float(x) for x in xs], [float(v) for v in ok[metric]], "o")
            else:
                cats = list(dict.fromkeys(str(x) for x in xs))
                ax.plot([cats.index(str(x)) for x in xs], [float(v) for v in ok[metric]], "o")
                ax.set_xticks(range(len(cats)), cats, rotation=30, ha="right", fontsize=8)
            ax.set_xlabel(p)
            drawn[p] = len(xs)
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    import json

    # the points of every panel, readable from the PNG's text chunk (tests, tools)
    meta = {"Description": json.dumps({"metric": metric, "points": drawn})}
    return _png(fig, meta), len(ok)


# -- stage graphs ---------------------------------------------------------------------------------
def _layers(order: list[str], ups: dict[str, list[str]]) -> dict[str, int]:
    depth: dict[str, int] = {}
    for n in order:   # graph order is topological
        depth[n] = 1 + max((depth[u] for u in ups.get(n, []) if u in depth), default=-1)
    return depth


def graph_png(sub, items: Iterable[Any] = (), title: str = "") -> bytes:
    """A stage graph (``sub.order`` names, ``sub.nodes[n].inputs``) as a PNG: one column per
    depth, one box per stage coloured by its mark (``items``: plan items or marks with
    ``stage``/``status``). A drawing is kept in the per-user cache (pipeline/core/memo.py) under
    the digest of what it shows, this module's code and matplotlib's version, so a rerun with
    the same graph and marks (a fully cached rerun) copies it instead of importing matplotlib."""
    status = {i.stage: i.status for i in items}
    order = list(sub.order)
    ups = {n: [u for us in sub.nodes[n].inputs.values() for u in us if u in sub.nodes] for n in order}
    return _drawn_once({"graph": [order, ups, status, title]},
                       lambda: _draw_graph(order, ups, status, title))


def _drawn_once(shows: dict[str, Any], draw) -> bytes:
    """``draw()``'s PNG, from the per-user cache when one was drawn for the same ``shows``."""
    import hashlib
    import json
    import os
    import tempfile
    from importlib.metadata import PackageNotFoundError, version

    from motorlab.pipeline.core.memo import cache_dir

    d = cache_dir()
    if d is None:
        return draw()
    try:
        mpl = version("matplotlib")
    except PackageNotFoundError:
        mpl = "?"
    digest = hashlib.sha256(json.dumps({**shows, "matplotlib": mpl, "code": _code_digest()},
                                       sort_keys=True, default=str).encode()).hexdigest()
    f = d / "figures" / f"{digest}.png"
    try:
        data = f.read_bytes()
        if data.startswith(b"\x89PNG"):
            return data
    except OSError:
        pass
    data = draw()
    try:   # written whole or not at all: a concurrent reader sees the old state or the new file
        f.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=f.parent, prefix=".png.", suffix=".tmp")
        with os.fdopen(fd, "wb") as out:
            out.write(data)
        os.replace(tmp, f)
        kept = sorted(f.parent.glob("*.png"), key=lambda p: p.stat().st_mtime)
        for old in kept[:-KEEP_DRAWINGS]:   # the oldest go first
            old.unlink(missing_ok=True)
    except OSError:
        pass
    return data


@lru_cache(maxsize=1)
def _code_digest() -> str:
    """This module's source digest (the drawings' code), read once per process."""
    import hashlib
    from pathlib import Path

    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()


def _draw_graph(order: list[str], ups: dict[str, list[str]], status: dict[str, str], title: str) -> bytes:
    from matplotlib.patches import FancyBboxPatch

    plt = _pyplot()
    depth = _layers(order, ups)
    cols: dict[int, list[str]] = {}
    for n in order:
        cols.setdefault(depth[n], []).append(n)
    tall = max(len(v) for v in cols.values()) if cols else 1
    fig, ax = plt.subplots(figsize=(min(3.0 * len(cols) + 1, 30), min(0.55 * tall + 1, 40)))
    pos = {}
    for d, names in cols.items():
        for j, n in enumerate(names):
            pos[n] = (d * 3.0, (tall - len(names)) / 2 + j)
    for n, us in ups.items():
        for u in us:
            (x0, y0), (x1, y1) = pos[u], pos[n]
            ax.annotate("", xy=(x1 - 1.1, y1), xytext=(x0 + 1.1, y0),
                        arrowprops={"arrowstyle": "->", "color": "#888", "lw": 0.8})
    for n, (x, y) in pos.items():
        colour = {"cached": "#d4edda", "run": "#ffe5b4"}.get(status.get(n, ""), "#ffffff")
        ax.add_patch(FancyBboxPatch((x - 1.1, y - 0.3), 2.2, 0.6, boxstyle="round,pad=0.02",
                                    fc=colour, ec="#555", lw=0.8))
        label = n.split("/", 1)[1] if "/" in n else n
        ax.text(x, y, label if len(label) <= 28 else label[:26] + "…", ha="center", va="center",
                fontsize=7)
    ax.set_xlim(-1.4, 3.0 * max(cols, default=0) + 1.4)
    ax.set_ylim(-0.8, tall - 0.2)
    ax.invert_yaxis()
    ax.axis("off")
    if title:
        ax.set_title(title, fontsize=9)
    return _png(fig)

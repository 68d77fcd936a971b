"""Report files of a run: tables as CSV/Markdown/Parquet, the report stage's value rendered to
files (cached in the store), and the provenance section. Knows nothing about Hydra."""
from __future__ import annotations

import logging
import socket
from pathlib import Path
from typing import TYPE_CHECKING, Any

from motorlab.pipeline.engine.fingerprint import library_versions

if TYPE_CHECKING:
    from motorlab.pipeline.engine.engine import Engine
    from motorlab.pipeline.engine.graph import Graph

log = logging.getLogger("motorlab")


def _md_table(df) -> str:
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in df.itertuples(index=False):
        cells = []
        for v in row:
            if isinstance(v, float):
                cells.append(f"{v:.6g}")
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def table_files(df, name: str) -> dict[str, bytes]:
    import io

    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    return {f"{name}.csv": df.to_csv(index=False).encode(), f"{name}.md": _md_table(df).encode(),
            f"{name}.parquet": buf.getvalue()}


def write_table(df, directory: Path, name: str) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for rel, data in table_files(df, name).items():
        (directory / rel).write_bytes(data)
        out.append(directory / rel)
    return out


def render_report(value: Any, name: str) -> tuple[dict[str, bytes], dict[str, Any]]:
    """A report stage's value as files (relative path -> bytes) under report/, plus its metrics."""
    import pandas as pd

    files: dict[str, bytes] = {}
    metrics: dict[str, Any] = {}
    if isinstance(value, pd.DataFrame):
        value = {"table": value}
    if not isinstance(value, dict):
        return files, metrics
    for k, v in value.items():
        if isinstance(v, pd.DataFrame):
            files.update(table_files(v, name if k == "table" else k[6:] if k.startswith("table_") else f"{name}_{k}"))
        elif isinstance(v, (bytes, bytearray)):
            ext = "png" if v[:4] == b"\x89PNG" else "mcap" if v[:5] == b"\x89MCAP" else "svg"
            files[f"{'rollouts' if ext == 'mcap' else 'figures'}/{k}.{ext}"] = bytes(v)
        elif k == "metrics" and isinstance(v, dict):
            metrics = v
        elif k == "files" and isinstance(v, dict):
            for fname, text in v.items():
                files[str(fname)] = text.encode() if isinstance(text, str) else bytes(text)
    return files, metrics


def write_files(directory: Path, files: dict[str, bytes]) -> None:
    root = directory.resolve()
    for rel, data in files.items():
        p = (directory / rel).resolve()
        if root not in p.parents:
            raise ValueError(f"report file {rel!r} escapes the report directory")
        p.parent.mkdir(parents=True, exist_ok=True)
        try:
            if p.is_file() and p.stat().st_size == len(data) and p.read_bytes() == data:
                continue   # unchanged: not rewritten (a watcher, rsync or make sees no change)
        except OSError:
            pass
        p.write_bytes(data)


def rendered_report(engine: Engine, graph: Graph, name: str) -> tuple[dict[str, bytes], dict[str, Any]]:
    """Report files for the report stage, from a cached rendering when there is one (a cached
    rerun then needs neither pandas nor the stage code)."""
    import base64

    from motorlab.pipeline.core import canonical
    from motorlab.pipeline.store.serialize import encode

    store = engine.store
    report = graph.report
    assert report is not None, "rendered_report: this pipeline has no report stage"
    rkey = canonical.digest({"render_of": engine.key(report), "name": name, "v": 1})
    try:
        if store.has(rkey):
            v = store.load(rkey)
            files = {rel: base64.b64decode(b) for rel, b in v["b64"].items()}
            files.update({rel: v[part] for rel, part in v["bins"].items()})
            return files, v["metrics"]
    except Exception as e:  # a bad rendering is just re-rendered
        log.warning("report rendering %s unusable (%s); re-rendering", rkey[:12], e)
        store.quarantine(rkey, str(e)) if store.writable else None
    files, metrics = render_report(engine.load(report), name)
    entry: dict[str, Any] = {"metrics": metrics, "b64": {}, "bins": {}}
    for i, (rel, data) in enumerate(files.items()):
        if data[:4] == b"\x89PNG" or data[:5] == b"\x89MCAP":
            entry["bins"][rel] = f"f{i}"
            entry[f"f{i}"] = data
        else:
            entry["b64"][rel] = base64.b64encode(data).decode()
    if store.writable:
        try:
            kind, parts = encode(entry)
            store.commit(rkey, kind, parts, {"stage": f"{graph.report}#render", "components": {"render_of": engine.key(report)}})
        except Exception as e:
            log.warning("could not cache the report rendering: %s", e)
    return files, metrics


def frame_scale(files: dict[str, bytes], scale: str | None) -> dict[str, bytes]:
    """Name the scale on every Markdown table of a report: a first line
    ``*Scale: quick — indicative …*`` unless the file names its scale already (the thesis
    report's title does). Thesis scale (or none) changes nothing."""
    if not scale or scale == "thesis":
        return files
    note = (f"*Scale: {scale} — fewer samples than the thesis, for a first look; numbers are "
            "indicative (`scale=thesis` for the thesis-scale run).*\n\n").encode()
    out = dict(files)
    for k, v in files.items():
        if k.endswith(".md") and "/" not in k and f"{scale} scale".encode() not in v[:400]:
            out[k] = note + v
    return out


def fill_provenance(files: dict[str, bytes], engine: Engine, graph: Graph, targets: list[str],
                    plain: dict[str, Any], wall_s: float) -> dict[str, bytes]:
    """Replace ``<!--PROVENANCE-->`` in HTML/Markdown report files with where every number came
    from: the store key of every stage, its original compute time, what ran now, versions, host."""
    import html

    mark = b"<!--PROVENANCE-->"
    if not any(mark in v for k, v in files.items() if k.endswith((".html", ".md"))):
        return files
    rows, total = [], 0.0
    for n in graph.needed(targets):
        key = engine.key(n)
        try:
            m = engine.store.manifest(key) or {}
        except Exception:
            m = {}
        t = float((m.get("timings") or {}).get("compute_s", 0.0))
        total += t
        rows.append((n, key, "computed now" if n in engine.executed else "cached", t, m.get("host", "?")))
    cfg = {k: v for k, v in plain.items() if k not in ("pipeline",)}
    import json as _json

    cfg_txt = _json.dumps(cfg, indent=1, default=str)
    libs = library_versions()
    h = ["<h2>Provenance</h2>",
         f"<p>Total compute time of all artifacts behind this report: <b>{total:.1f} s</b> "
         f"({total / 60:.1f} min, summed over stages as first computed); this run took {wall_s:.1f} s "
         f"({len(engine.executed)} of {len(rows)} stages computed now). Host {html.escape(socket.gethostname())}; "
         + ", ".join(f"{k} {v}" for k, v in libs.items()) + ".</p>",
         "<details><summary>Store key of every artifact</summary><table><tr><th>stage</th><th>key</th>"
         "<th>this run</th><th>compute (s)</th><th>computed on</th></tr>"]
    for n, key, st, t, host in rows:
        h.append(f"<tr><td style='text-align:left'>{html.escape(n)}</td><td><code>{key}</code></td>"
                 f"<td>{st}</td><td>{t:.2f}</td><td>{html.escape(str(host))}</td></tr>")
    h.append("</table></details>")
    h.append(f"<details><summary>Config</summary><pre>{html.escape(cfg_txt)}</pre></details>")
    md = ["## Provenance", "",
          f"Total compute time behind this report: {total:.1f} s ({total / 60:.1f} min); this run: {wall_s:.1f} s, "
          f"{len(engine.executed)} of {len(rows)} stages computed now. Host {socket.gethostname()}; "
          + ", ".join(f"{k} {v}" for k, v in libs.items()) + ".", "",
          "| stage | key | this run | compute (s) |", "|---|---|---|---|"]
    md += [f"| {n} | `{key[:16]}` | {st} | {t:.2f} |" for n, key, st, t, _ in rows]
    out = dict(files)
    for k, v in files.items():
        if k.endswith(".html"):
            out[k] = v.replace(mark, "\n".join(h).encode())
        elif k.endswith(".md"):
            out[k] = v.replace(mark, "\n".join(md).encode())
    return out



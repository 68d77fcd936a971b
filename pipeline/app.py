"""The Hydra edge: compose/validate configs, run a job, write its report, build sweep tables.

This is the only module (with ``pipeline.cli``) that touches Hydra or OmegaConf.
"""
from __future__ import annotations

import json
import logging
import os
import socket
import time
import traceback
import uuid
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from pipeline.engine import Engine
from pipeline.fingerprint import library_versions
from pipeline.graph import Graph
from pipeline.paths import conf_dir, default_store
from pipeline.schema import validate
from pipeline.store import Store

log = logging.getLogger("motorlab")

_UID = f"{os.getpid()}-{uuid.uuid4().hex[:6]}"


def _register_resolvers() -> None:
    if not OmegaConf.has_resolver("motorlab_uid"):
        # distinct run/sweep dirs even for two launches in the same second
        OmegaConf.register_new_resolver("motorlab_uid", lambda: _UID, use_cache=True)


_register_resolvers()


def to_plain(cfg: DictConfig) -> dict[str, Any]:
    c = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
    assert isinstance(c, dict)
    c.pop("hydra", None)
    return c


def make_store(plain: dict[str, Any]) -> Store:
    path = plain.get("store")
    return Store(Path(path) if path else default_store())


HYDRA_RESERVED = {"_target_", "_recursive_", "_convert_", "_partial_", "_args_"}


def _strip_meta(v: Any) -> Any:
    """Drop Motorlab's own ``_name_`` metadata keys (e.g. ``_muscles_``) before instantiation."""
    if isinstance(v, dict):
        return {k: _strip_meta(x) for k, x in v.items()
                if not (k.startswith("_") and k.endswith("_") and k not in HYDRA_RESERVED)}
    if isinstance(v, list):
        return [_strip_meta(x) for x in v]
    return v


def instantiate(v: Any) -> Any:
    from hydra.utils import instantiate as hy

    if isinstance(v, dict) and "_target_" in v:
        return hy(_strip_meta(v), _convert_="all")
    if isinstance(v, list):
        return [instantiate(x) for x in v]
    if isinstance(v, dict):
        return {k: instantiate(x) for k, x in v.items()}
    return v


def _part_overrides(overrides: list[str], part: str, scale: str | None = None) -> list[str]:
    def own(o: str) -> bool:  # overrides that belong to the composite, not to its parts
        k = o.lstrip("+~").split("=")[0]
        return k in ("experiment", "outputs", "name") or k.startswith(("params", "hydra"))

    keep = [o for o in overrides if not own(o)]
    # the composite's scale (its own default, e.g. thesis) holds for every part unless overridden
    if scale and not any(o.lstrip("+~").split("=")[0] == "scale" for o in keep):
        keep = [f"scale={scale}"] + keep
    return [f"experiment={part}"] + keep


# -- issue-19 hook (muscles group): a composite passes `muscles=` to its finger parts only -------
def _finger_parts_only(plain: dict[str, Any]) -> dict[str, Any]:
    """Drop ``plant.muscle_model`` (set by ``muscles=``) where the plant takes no such parameter
    (returns a new dict then, else ``plain`` itself): a composite's own plant, or a non-finger part
    (which is recomposed without ``muscles=``). Run alone, such a config is refused."""
    import inspect

    from pipeline.schema import _import_target

    plant = plain.get("plant")
    if isinstance(plant, dict) and "muscle_model" in plant and "_target_" in plant:
        target = _import_target(plant["_target_"], "plant")
        if "muscle_model" not in inspect.signature(target).parameters:
            plain = {**plain, "plant": {k: v for k, v in plant.items() if k != "muscle_model"}}
    return plain
# -- end of issue-19 hook ---------------------------------------------------------------------


def build(plain: dict[str, Any], overrides: list[str] | None = None) -> tuple[Graph, Engine, list[str]]:
    """Validate a composed config and build its graph and engine.

    A composite pipeline (``parts: [experiment, …]``, e.g. the thesis) composes each part as its
    own experiment with the same overrides and merges their graphs: keys are those of the parts
    run alone, so the thesis and the single tables share every artifact.
    """
    if isinstance(plain.get("pipeline"), dict) and plain["pipeline"].get("parts"):
        plain = _finger_parts_only(plain)  # issue-19 hook
    store = make_store(plain)
    stamps = store.root / "validated"
    new_stamps = validate(plain, stamps if stamps.is_dir() else None)
    pipe = plain.get("pipeline")
    if not isinstance(pipe, dict):
        from pipeline.graph import GraphError

        raise GraphError("no pipeline selected (pipeline=...)")
    parts = None
    if pipe.get("parts"):
        parts = {}
        for part in pipe["parts"]:
            part_ov = _part_overrides(overrides or [], part, (plain.get("scale") or {}).get("name"))
            sub = to_plain(compose(part_ov))
            if _finger_parts_only(sub) is not sub:  # issue-19 hook: compose it without muscles=
                sub = to_plain(compose([o for o in part_ov if o.lstrip("+~").split("=")[0] != "muscles"]))
            g, _, _ = build(sub)
            parts[part] = g
        pipe = {k: v for k, v in pipe.items() if k != "parts"}
    graph = Graph.from_spec(pipe, parts=parts)
    targets = plain.get("outputs") or ([graph.report] if graph.report else graph.sinks())
    engine = Engine(graph, store, seed=plain.get("seed", 0),
                    cache_salt=plain.get("cache_salt", ""), instantiate=instantiate,
                    executor=plain.get("executor"), scope=str(plain.get("name") or ""))
    graph.needed(targets)  # validates target names
    if new_stamps and store.writable:  # only a config that passed every check leaves a trace
        try:
            stamps.mkdir(parents=True, exist_ok=True)
            for d in new_stamps:
                (stamps / d).touch()
        except OSError:
            pass
    return graph, engine, targets


def compose(overrides: list[str]) -> DictConfig:
    """Compose the root config with overrides (also from inside a running Hydra job)."""
    from hydra import compose as hcompose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig

    gh = GlobalHydra.instance()
    saved = gh.hydra if gh.is_initialized() else None
    saved_hc = HydraConfig.instance().cfg
    if saved is not None:
        gh.clear()
    try:
        with initialize_config_dir(config_dir=str(conf_dir()), version_base=None, job_name="motorlab"):
            return hcompose(config_name="config", overrides=overrides)
    finally:
        if saved is not None:
            GlobalHydra.instance().initialize(saved)
        HydraConfig.instance().cfg = saved_hc


def experiment_name(plain: dict[str, Any]) -> str:
    return str(plain.get("name") or "run")


# -- writing a run's report ---------------------------------------------------------------------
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
        p.write_bytes(data)


def rendered_report(engine: Engine, graph: Graph, name: str) -> tuple[dict[str, bytes], dict[str, Any]]:
    """Report files for the report stage, from a cached rendering when there is one (a cached
    rerun then needs neither pandas nor the stage code)."""
    import base64

    from pipeline import canonical
    from pipeline.serialize import encode

    store = engine.store
    rkey = canonical.digest({"render_of": engine.key(graph.report), "name": name, "v": 1})
    try:
        if store.has(rkey):
            v = store.load(rkey)
            files = {rel: base64.b64decode(b) for rel, b in v["b64"].items()}
            files.update({rel: v[part] for rel, part in v["bins"].items()})
            return files, v["metrics"]
    except Exception as e:  # a bad rendering is just re-rendered
        log.warning("report rendering %s unusable (%s); re-rendering", rkey[:12], e)
        store.quarantine(rkey, str(e)) if store.writable else None
    files, metrics = render_report(engine._load(graph.report), name)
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
            store.commit(rkey, kind, parts, {"stage": f"{graph.report}#render", "components": {"render_of": engine.key(graph.report)}})
        except Exception as e:
            log.warning("could not cache the report rendering: %s", e)
    return files, metrics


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


# -- one job -------------------------------------------------------------------------------------
def run_job(cfg: DictConfig) -> dict[str, Any]:
    """Hydra task function: run the pipeline for one composed config."""
    from hydra.core.hydra_config import HydraConfig

    hc = HydraConfig.get()
    run_dir = Path(hc.runtime.output_dir)
    plain = to_plain(cfg)
    name = experiment_name(plain)
    overrides = list(hc.overrides.task)
    is_multi = str(hc.mode) == "RunMode.MULTIRUN"
    sweep_id = Path(hc.sweep.dir).name if is_multi else None
    job_num = hc.job.num if is_multi else 0
    record: dict[str, Any] = {"experiment": name, "overrides": overrides, "run_dir": str(run_dir),
                              "host": socket.gethostname(), "pid": os.getpid(), "started": time.time(),
                              "job": job_num, "sweep": sweep_id}
    store = None
    try:
        graph, engine, targets = build(plain, overrides)
        store = engine.store
        t0 = time.perf_counter()
        engine.run(targets, load=False)
        record["keys"] = {n: engine.key(n) for n in graph.needed(targets)}
        record["executed"] = engine.executed
        metrics: dict[str, Any] = {}
        if graph.report and graph.report in targets:
            files, metrics = rendered_report(engine, graph, name)
            record["wall_s"] = time.perf_counter() - t0
            files = fill_provenance(files, engine, graph, targets, plain, record["wall_s"])
            write_files(run_dir / "report", files)
        record["wall_s"] = time.perf_counter() - t0
        record.update(status="ok", metrics=metrics)
        prov = {"experiment": name, "overrides": overrides, "keys": record["keys"],
                "timings": engine.timings, "libs": library_versions(), "host": record["host"],
                "wall_s": record["wall_s"], "store": str(engine.store.root)}
        (run_dir / "report").mkdir(parents=True, exist_ok=True)
        (run_dir / "report" / "provenance.json").write_text(json.dumps(prov, indent=1, default=str))
        log.info("report written to %s", run_dir / "report")
        return record
    except Exception as e:
        record.update(status="failed", error=f"{type(e).__name__}: {e}", traceback=traceback.format_exc())
        raise
    finally:
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "job.json").write_text(json.dumps(record, indent=1, default=str))
        if store is None:
            try:
                store = make_store(plain)
            except Exception:
                store = None
        if store is not None:
            store.write_record(f"runs/{time.strftime('%Y%m%d')}-{uuid.uuid4().hex[:12]}.json",
                               {k: v for k, v in record.items() if k != "traceback"})
            if sweep_id:
                store.write_record(f"sweeps/{sweep_id}/{job_num:05d}.json",
                                   {k: v for k, v in record.items() if k != "traceback"})


# -- sweeps --------------------------------------------------------------------------------------
class MotorlabCallback(Callback):
    """Hydra callback: remembers the sweep directory and store so the CLI can build the sweep table."""

    last_sweep: dict[str, Any] = {}

    def __init__(self, **_: Any) -> None:
        pass

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        MotorlabCallback.last_sweep = {"dir": str(Path(config.hydra.sweep.dir).absolute()),
                                       "store": config.get("store")}


def _override_map(overrides: list[str]) -> dict[str, str]:
    out = {}
    for o in overrides:
        k, _, v = o.partition("=")
        out[k.lstrip("+~")] = v
    return out


def sweep_table(records: list[dict[str, Any]]):
    """One row per job: the swept override keys, status, and the job's metrics."""
    import pandas as pd

    maps = [_override_map(r.get("overrides", [])) for r in records]
    keys = sorted({k for m in maps for k in m})
    swept = [k for k in keys if len({m.get(k) for m in maps}) > 1] or keys
    rows = []
    for r, m in sorted(zip(records, maps), key=lambda rm: rm[0].get("job", 0)):
        row: dict[str, Any] = {"job": r.get("job", 0)}
        row.update({k: m.get(k) for k in swept})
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
    failed = [r for r in recs if r.get("status") != "ok"]
    return df, failed

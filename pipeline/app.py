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


def build(plain: dict[str, Any]) -> tuple[Graph, Engine, list[str]]:
    validate(plain)
    pipe = plain.get("pipeline")
    if not isinstance(pipe, dict):
        from pipeline.graph import GraphError

        raise GraphError("no pipeline selected (pipeline=...)")
    graph = Graph.from_spec(pipe)
    targets = plain.get("outputs") or ([graph.report] if graph.report else graph.sinks())
    engine = Engine(graph, make_store(plain), seed=plain.get("seed", 0),
                    cache_salt=plain.get("cache_salt", ""), instantiate=instantiate)
    graph.needed(targets)  # validates target names
    return graph, engine, targets


def compose(overrides: list[str]) -> DictConfig:
    from hydra import compose as hcompose, initialize_config_dir

    with initialize_config_dir(config_dir=str(conf_dir()), version_base=None, job_name="motorlab"):
        return hcompose(config_name="config", overrides=overrides)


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


def write_table(df, directory: Path, name: str) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    out = [directory / f"{name}.csv", directory / f"{name}.md", directory / f"{name}.parquet"]
    df.to_csv(out[0], index=False)
    out[1].write_text(_md_table(df))
    df.to_parquet(out[2], index=False)
    return out


def write_report(value: Any, run_dir: Path, name: str) -> dict[str, Any]:
    """Write a report stage's value under run_dir/report; return its metrics."""
    import pandas as pd

    rep = run_dir / "report"
    rep.mkdir(parents=True, exist_ok=True)
    metrics: dict[str, Any] = {}
    if isinstance(value, pd.DataFrame):
        write_table(value, rep, name)
        return metrics
    if not isinstance(value, dict):
        return metrics
    for k, v in value.items():
        if isinstance(v, pd.DataFrame):
            write_table(v, rep, name if k == "table" else f"{name}_{k}" if not k.startswith("table_") else k[6:])
        elif isinstance(v, (bytes, bytearray)):
            ext = "png" if v[:4] == b"\x89PNG" else "mcap" if v[:5] == b"\x89MCAP" else "svg"
            sub = rep / ("figures" if ext != "mcap" else "rollouts")
            sub.mkdir(exist_ok=True)
            (sub / f"{k}.{ext}").write_bytes(v)
        elif k == "metrics" and isinstance(v, dict):
            metrics = v
        elif k == "files" and isinstance(v, dict):
            for fname, text in v.items():
                p = (rep / fname).resolve()
                if rep.resolve() not in p.parents:
                    raise ValueError(f"report file {fname!r} escapes the report directory")
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_text(text)
    return metrics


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
        graph, engine, targets = build(plain)
        store = engine.store
        t0 = time.perf_counter()
        out = engine.run(targets)
        record["wall_s"] = time.perf_counter() - t0
        record["keys"] = {n: engine.key(n) for n in graph.needed(targets)}
        record["executed"] = engine.executed
        metrics: dict[str, Any] = {}
        if graph.report and graph.report in out:
            metrics = write_report(out[graph.report], run_dir, name)
        record.update(status="ok", metrics=metrics)
        prov = {"experiment": name, "overrides": overrides, "keys": record["keys"],
                "timings": engine.timings, "libs": library_versions(), "host": record["host"],
                "wall_s": record["wall_s"], "store": str(engine.store.root)}
        (run_dir / "report").mkdir(parents=True, exist_ok=True)
        (run_dir / "report" / "provenance.json").write_text(json.dumps(prov, indent=1, default=str))
        if not is_multi and metrics:
            import pandas as pd

            write_table(pd.DataFrame([metrics]), run_dir / "report", f"{name}_metrics")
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
class MotorlabCallback:
    """Hydra callback: remembers the sweep directory so the CLI can build the sweep table."""

    last_sweep: dict[str, Any] = {}

    def __init__(self, **_: Any) -> None:
        pass

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        MotorlabCallback.last_sweep = {"dir": str(Path(config.hydra.sweep.dir).absolute()),
                                       "store": config.get("store")}

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        pass

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        pass

    def on_run_end(self, config: DictConfig, **kwargs: Any) -> None:
        pass

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        pass

    def on_job_end(self, config: DictConfig, job_return: Any, **kwargs: Any) -> None:
        pass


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

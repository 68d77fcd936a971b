"""The Hydra edge: build a composed config's graph and engine, Hydra's task function, the sweep
callback. Hydra and OmegaConf stay inside ``pipeline/`` (stages and domain code receive plain
objects): configs are composed in one place, :mod:`motorlab.pipeline.config.compose` (which
every caller uses: pre-validation, this app, run records' defaults); ``_target_`` subtrees are
built by :mod:`motorlab.pipeline.engine.instantiate` (and, to check them at plan time, by
:mod:`motorlab.pipeline.config.components`); the other modules of ``config/`` and ``cli/`` read
composed configs, parse overrides or list config groups. Report files live in
:mod:`motorlab.pipeline.results.report_files`, job records and sweep tables in :mod:`motorlab.pipeline.results.records`; their
names (and the composition functions) are re-exported here for existing callers.
"""
from __future__ import annotations

import json
import logging
import os
import re
import socket
import time
import traceback
import uuid
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from motorlab.pipeline.config.compose import (  # noqa: F401 (re-exported)
    Source,
    _key,
    compose,
    group_options,
    to_plain,
    user_searchpath,
    with_searchpath,
)
from motorlab.pipeline.config.compose_memo import compose_plain
from motorlab.pipeline.config.schema import check_overrides, validate
from motorlab.pipeline.core.memo import Memo
from motorlab.pipeline.core.paths import default_store
from motorlab.pipeline.engine.engine import Engine
from motorlab.pipeline.engine.fingerprint import library_versions
from motorlab.pipeline.engine.graph import Graph
from motorlab.pipeline.engine.instantiate import instantiate
from motorlab.pipeline.results.records import finish_sweep, sweep_records, sweep_table  # noqa: F401 (re-exported)
from motorlab.pipeline.results.report_files import (  # noqa: F401
    fill_provenance,
    frame_scale,
    render_report,
    rendered_report,
    table_files,
    write_files,
    write_table,
)
from motorlab.pipeline.store.store import Store

log = logging.getLogger("motorlab")



def make_store(plain: dict[str, Any]) -> Store:
    path = plain.get("store")
    store = Store(Path(path) if path else default_store())
    from motorlab.pipeline.store.runcache import attach, check_block

    check_block(plain.get("remote"))     # the config's remote: block (remote.pull / remote.push)
    return attach(store, plain)


def _part_overrides(overrides: list[str], part: str, scale: str | None = None) -> list[str]:
    def own(o: str) -> bool:  # overrides that belong to the composite, not to its parts
        k = o.lstrip("+~").split("=")[0]
        return k in ("experiment", "outputs", "name") or k.startswith(("params", "hydra"))

    keep = [o for o in overrides if not own(o)]
    # the composite's scale (its own default, e.g. thesis) holds for every part unless overridden
    if scale and not any(o.lstrip("+~").split("=")[0] == "scale" for o in keep):
        keep = [f"scale={scale}"] + keep
    return [f"experiment={part}"] + keep


def part_spec(entry: Any) -> tuple[str, str, list[str]]:
    """A composite's part as ``(name, experiment, extra overrides)``: an experiment name
    (``table_4_1``), or a mapping ``{name, experiment, overrides: [...]}`` that runs an experiment
    under its own overrides (``{name: table_4_1_thesis_muscles, experiment: table_4_1,
    overrides: [muscles=thesis]}``). The extra overrides come last, so they win over the
    composite's own; the part's keys are those of ``motorlab run experiment=<experiment> <overrides>``."""
    from motorlab.pipeline.engine.graph import GraphError

    if isinstance(entry, str) and entry:
        return entry, entry, []
    if isinstance(entry, dict):
        unknown = set(entry) - {"name", "experiment", "overrides"}
        name, exp, ov = entry.get("name"), entry.get("experiment"), entry.get("overrides", [])
        if (not unknown and isinstance(name, str) and re.fullmatch(r"[A-Za-z0-9_.-]+", name)
                and isinstance(exp, str) and exp
                and isinstance(ov, list) and all(isinstance(o, str) and "=" in o for o in ov)):
            return name, exp, [str(o) for o in ov]
    raise GraphError(f"composite part {entry!r}: expected an experiment name, or a mapping "
                     "{name: <letters, digits, _ . ->, experiment: <name>, overrides: [key=value, ...]}")


#: builds pre-validation made in this process, for its Hydra job to take (one use each): the
#: CLI composes and validates every job before Hydra starts; the job's own config is the same
#: (same command line, same process, same working directory), so it need not be built twice.
_PREBUILT: dict[str, tuple[Graph, Engine, list[str]]] = {}


def _prebuilt_key(plain: dict[str, Any], overrides: list[str] | None) -> str:
    return json.dumps([plain, list(overrides or []), os.getcwd()], sort_keys=True, default=repr)


def prebuild(plain: dict[str, Any], overrides: list[str] | None = None,
             source: "Source | None" = None) -> tuple[Graph, Engine, list[str]]:
    """:func:`build`, kept for this process's Hydra job of the same config (:func:`run_job`)."""
    key = _prebuilt_key(plain, overrides)   # before build: validation fills in derived keys
    built = build(plain, overrides, source)
    _PREBUILT[key] = built
    return built


def _build_job(plain: dict[str, Any], overrides: list[str], source: "Source") -> tuple[Graph, Engine, list[str]]:
    """The job's graph and engine: pre-validation's build of the same config when this process
    made one (taken once, so two jobs never share an engine), else a new build."""
    built = _PREBUILT.pop(_prebuilt_key(plain, overrides), None)
    return built if built is not None else build(plain, overrides, source)


def build(plain: dict[str, Any], overrides: list[str] | None = None,
          source: "Source | None" = None) -> tuple[Graph, Engine, list[str]]:
    """Validate a composed config and build its graph and engine.

    A composite pipeline (``parts: [experiment, …]``, e.g. the thesis) composes each part as its
    own experiment with the same overrides (and the same config ``source``) and merges their
    graphs: keys are those of the parts run alone, so the thesis and the single tables share
    every artifact.
    """
    store = make_store(plain)
    stamps = store.root / "validated"
    new_stamps = validate(plain, stamps if stamps.is_dir() else None)
    check_overrides(plain, overrides)  # an override no stage reads is an error
    pipe = plain.get("pipeline")
    if not isinstance(pipe, dict):
        from motorlab.pipeline.engine.graph import GraphError

        raise GraphError("no pipeline selected (pipeline=...)")
    parts = None
    if pipe.get("parts"):
        parts = {}
        for entry in pipe["parts"]:
            part, exp, extra = part_spec(entry)
            sub_ov = _part_overrides(overrides or [], exp, (plain.get("scale") or {}).get("name")) + extra
            sub = compose_plain(sub_ov, source)   # from the memo while nothing changed
            g, _, _ = build(sub, source=source)
            parts[part] = g
        pipe = {k: v for k, v in pipe.items() if k != "parts"}
    graph = Graph.from_spec(pipe, parts=parts)
    targets = plain.get("outputs") or ([graph.report] if graph.report else graph.sinks())
    engine = Engine(graph, store, seed=plain.get("seed", 0),
                    cache_salt=plain.get("cache_salt", ""), instantiate=instantiate,
                    executor=plain.get("executor"), scope=str(plain.get("name") or ""),
                    scale=str((plain.get("scale") or {}).get("name") or ""))
    graph.needed(targets)  # validates target names
    if new_stamps and store.writable:  # only a config that passed every check leaves a trace
        try:
            stamps.mkdir(parents=True, exist_ok=True)
            for d in new_stamps:
                (stamps / d).touch()
        except OSError:
            pass
    return graph, engine, targets


# -- workspace diagnostics, printed from the diagnose stages' outputs -------------------
def check_diagnostics(engine: Engine, graph: Graph, targets: list[str], plain: dict[str, Any]) -> list[str]:
    """Run (or load, when cached) every ``diagnose`` stage whose inputs the run needs anyway, and
    log ONE warning line per distinct degenerate design (naming the fix to try); with
    ``diagnostics.strict: true`` raise :class:`motorlab.pipeline.core.errors.DegenerateDesign` instead (the run
    fails, exit 1, one line). :func:`run_job` calls it before the rest of the pipeline under
    ``strict`` (so a strict run stops before the expensive stages), else after it (the diagnose
    stages are then already computed or cached). Returns the warning lines."""
    needed = set(graph.needed(targets))
    # the run's own targets (outputs=[...]) get no extra stage; a full run (the report) gets
    # every diagnose stage whose inputs it computes anyway (tracking_single's report reads none)
    chosen = bool(plain.get("outputs"))
    diag = [n for n, node in graph.nodes.items()
            if node.base == "diagnose" and node.inputs and (n in needed or not chosen)
            and all(u in needed for ups in node.inputs.values() for u in ups)]
    if not diag:
        return []
    texts = _diagnose_warnings(engine, diag)
    by_text: dict[str, list[str]] = {}
    for n in diag:
        text = texts.get(n)
        if text:
            by_text.setdefault(str(text), []).append(n.rpartition("/")[0] or n)
    lines = [f"{text} ({', '.join(names)})" if any("/" in n for n in diag) else text
             for text, names in by_text.items()]
    strict = bool((plain.get("diagnostics") or {}).get("strict", False))
    if lines and strict:
        from motorlab.pipeline.core.errors import DegenerateDesign

        raise DegenerateDesign(lines[0] + " [diagnostics.strict=true]")
    for line in lines:
        log.warning("%s", line)
    return lines


_WARNINGS = Memo("diagnose-warnings")   # {stage key: [digest of its manifest, warning]}


def _manifest_digest(engine: Engine, key: str) -> str | None:
    import hashlib

    try:
        return hashlib.sha256(engine.store.manifest_path(key).read_bytes()).hexdigest()
    except (OSError, ValueError):
        return None


def _diagnose_warnings(engine: Engine, diag: list[str]) -> dict[str, str]:
    """{diagnose stage: its warning text ("" for none)}. A committed entry's warning is
    memoised per user against the digest of the entry's manifest (one per commit: a recomputed
    entry has another), so a cached run need not load the entry (and import what decodes it)."""
    out: dict[str, str] = {}
    for n in diag:
        ident = _manifest_digest(engine, engine.key(n))
        hit = _WARNINGS.get(engine.key(n), ident) if ident else None
        if isinstance(hit, str):
            out[n] = hit
    rest = [n for n in diag if n not in out]
    if rest:
        values = engine.run(rest, load=True)
        for n in rest:
            v = values.get(n)
            out[n] = str(v.get("warning") or "") if isinstance(v, dict) else ""
            ident = _manifest_digest(engine, engine.key(n))
            if ident:
                _WARNINGS.put(engine.key(n), ident, out[n])
    return out


def experiment_name(plain: dict[str, Any]) -> str:
    return str(plain.get("name") or "run")


# -- writing a run's report ---------------------------------------------------------------------
def objective_value(metric: str, metrics: dict[str, Any]) -> float:
    """The table metric named by the root ``objective`` key, as the float a sweeper optimises."""
    v = metrics.get(metric)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        nums = sorted(k for k, x in metrics.items() if isinstance(x, (int, float)) and not isinstance(x, bool))
        raise ValueError(f"objective: {metric!r} is not a numeric metric of this run's table "
                         f"(numeric metrics: {', '.join(nums) or 'none; the table has more than one row'})")
    return float(v)


def _sweep_size(hc: Any) -> int | None:
    """Jobs in this sweep: counted by the CLI's pre-validation, else the sweeper's ``n_trials``."""
    env = os.environ.get("MOTORLAB_SWEEP_JOBS")
    if env and env.isdigit():
        return int(env)
    n = hc.sweeper.get("n_trials") if hasattr(hc.sweeper, "get") else None
    return int(n) if isinstance(n, int) else None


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
    if is_multi:
        total = _sweep_size(hc)
        log.info("job %d%s: %s", job_num + 1, f"/{total}" if total else "", " ".join(overrides))
    log.info("%s", _scale_line(name, plain))
    store: Store | None = None
    from motorlab.pipeline.results.provenance import provenance  # what a tracker records
    record["provenance"] = provenance(plain)
    try:
        graph, engine, targets = _build_job(plain, overrides, Source.of_job())
        store = engine.store
        t0 = time.perf_counter()
        strict = bool((plain.get("diagnostics") or {}).get("strict", False))
        if strict:   # a strict run stops before the expensive stages
            check_diagnostics(engine, graph, targets, plain)
        engine.run(targets, load=False)
        if not strict:   # one warning line per degenerate design (cached too)
            check_diagnostics(engine, graph, targets, plain)
        record["keys"] = {n: engine.key(n) for n in graph.needed(targets)}
        record["executed"] = engine.executed
        metrics: dict[str, Any] = {}
        if graph.report and graph.report in targets:
            metrics = _write_report(engine, graph, targets, plain, record, run_dir / "report", t0)
        record["wall_s"] = time.perf_counter() - t0
        record.update(status="ok", metrics=metrics)
        if plain.get("objective"):
            record["objective"] = objective_value(plain["objective"], metrics)
            record["objective_metric"] = str(plain["objective"])
        prov = {"experiment": name, "overrides": overrides, "keys": record["keys"],
                "timings": engine.timings, "libs": library_versions(), "host": record["host"],
                "wall_s": record["wall_s"], "store": str(engine.store.root),
                **record["provenance"]}   # git state, platform, scale, composed config
        (run_dir / "report").mkdir(parents=True, exist_ok=True)
        (run_dir / "report" / "provenance.json").write_text(json.dumps(prov, indent=1, default=str))
        log.info("report written to %s", run_dir / "report")
        MotorlabCallback.last_report = str(run_dir / "report")
        return record
    except Exception as e:
        record.update(status="failed", error=f"{type(e).__name__}: {e}", traceback=traceback.format_exc())
        raise
    finally:
        _record_job(record, run_dir, Path(hc.sweep.dir) if is_multi else None, store, plain)


def _scale_line(name: str, plain: dict[str, Any]) -> str:
    """The run's first line: the experiment and its scale (the default, quick, is easy to miss)."""
    scale = plain.get("scale")
    sname = scale.get("name") if isinstance(scale, dict) else None
    if not sname:
        return f"experiment {name}"
    hint = "" if sname == "thesis" else " (indicative sizes; scale=thesis runs the thesis's)"
    return f"experiment {name} at scale={sname}{hint}"


def _write_report(engine: Engine, graph: Graph, targets: list[str], plain: dict[str, Any],
                  record: dict[str, Any], out: Path, t0: float) -> dict[str, Any]:
    """Render (or load the cached rendering of) the report and write its files to ``out``, with
    provenance, stage graphs and the scale on every page; returns the report's metrics."""
    files, metrics = rendered_report(engine, graph, record["experiment"])
    record["wall_s"] = time.perf_counter() - t0
    files = fill_provenance(files, engine, graph, targets, plain, record["wall_s"])
    from motorlab.pipeline.results.drawgraph import embed_graphs  # the report's stage graphs

    files = embed_graphs(files, graph, engine.executed)
    files = frame_scale(files, record["provenance"]["scale"])   # scale on every page
    write_files(out, files)
    return metrics


def _record_job(record: dict[str, Any], run_dir: Path, sweep_dir: Path | None, store: Store | None,
                plain: dict[str, Any]) -> None:
    """Leave the job's record — ``job.json`` in its directory, ``outputs/latest`` (or
    ``multirun/latest``), and the store's run (and sweep) records — whether it succeeded or not."""
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "job.json").write_text(json.dumps(record, indent=1, default=str))
    from motorlab.pipeline.results.runs import link_latest  # outputs/latest, multirun/latest

    link_latest(run_dir, sweep_dir)
    if store is None:
        try:
            store = make_store(plain)
        except Exception:
            store = None
    if store is not None:
        entry = {k: v for k, v in record.items() if k != "traceback"}
        store.write_record(f"runs/{time.strftime('%Y%m%d')}-{uuid.uuid4().hex[:12]}.json", entry)
        if record.get("sweep"):
            store.write_record(f"sweeps/{record['sweep']}/{record['job']:05d}.json", entry)


# -- sweeps --------------------------------------------------------------------------------------
class MotorlabCallback(Callback):
    """Hydra callback: remembers the sweep directory and store so the CLI can build the sweep table."""

    last_sweep: dict[str, Any] = {}
    last_report: str | None = None   # the report directory of the last job run in this process

    def __init__(self, **_: Any) -> None:
        pass

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        MotorlabCallback.last_sweep = {"dir": str(Path(config.hydra.sweep.dir).absolute()),
                                       "store": config.get("store")}

"""Optional MLflow tracking (``logger=mlflow``; ``pip install 'motorlab[mlflow]'``).

A Hydra callback (added by ``conf/logger/mlflow.yaml``) that logs every job as an MLflow run:

* params: the composed config, flattened (``learner.n_neighbors`` → ``3``; the job record's
  ``provenance.config``), the overrides (which win) and ``experiment``;
* metrics: every numeric table metric — the job record's metrics and each numeric cell of the
  report's table (``<name>.parquet``): a one-row table as ``<column>``, a longer one as
  ``<label column>_<label>/<column>`` (``k_4/error_cm``);
* tags: ``motorlab.key.<stage>`` = the store key of every stage, ``motorlab.status``,
  ``motorlab.run_dir``, ``motorlab.experiment`` (and ``motorlab.error`` for a failed job), the git
  commit and dirty flag of the project and of Motorlab (``motorlab.git.<which>.commit`` /
  ``.dirty``, and MLflow's ``mlflow.source.git.commit``), ``motorlab.scale``,
  ``motorlab.python`` and ``motorlab.platform``;
* artifacts: the report directory (tables, figures, MCAP rollouts under ``report/rollouts``).

A sweep is one parent run (created at the sweep's start, named after the sweep directory) with
a nested child per job (MLflow's ``mlflow.parentRunId`` tag); the parent's id is kept in
``<sweep dir>/mlflow_parent.json`` so jobs in other processes find it.
``tracking_uri`` defaults to ``sqlite:///mlflow.db`` in the working directory (MLflow's own
local default); a local SQLite store keeps its artifacts in ``mlartifacts/`` beside the database.
"""
from __future__ import annotations

import json
import logging
import math
import re
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback

log = logging.getLogger("motorlab")

PARENT_FILE = "mlflow_parent.json"


def _client(uri: str):
    try:
        from mlflow.tracking import MlflowClient
    except ImportError as e:  # pragma: no cover - exercised only without the extra
        raise ImportError("logger=mlflow needs MLflow: pip install 'motorlab[mlflow]'") from e
    return MlflowClient(tracking_uri=uri)


def _safe(name: str) -> str:
    """A metric / param / tag name MLflow accepts (letters, digits, _ - . / and space)."""
    return re.sub(r"[^\w./\- ]", "_", str(name))[:250]


def _experiment_id(client, name: str, uri: str) -> str:
    exp = client.get_experiment_by_name(name)
    if exp is not None:
        return exp.experiment_id
    loc = None
    if uri.startswith("sqlite:///"):
        db = Path(uri[len("sqlite:///"):])
        loc = (db.absolute().parent / "mlartifacts").as_uri()
    try:
        return client.create_experiment(name, artifact_location=loc)
    except Exception:  # created meanwhile by a parallel job
        exp = client.get_experiment_by_name(name)
        if exp is None:
            raise
        return exp.experiment_id


def _number(v: Any) -> float | None:
    if isinstance(v, bool) or v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def table_metrics(report_dir: Path, name: str) -> dict[str, float]:
    """Every numeric cell of ``report/<name>.parquet`` as a metric (see the module docstring)."""
    p = Path(report_dir) / f"{name}.parquet"
    if not p.is_file():
        return {}
    import pandas as pd

    df = pd.read_parquet(p)
    out: dict[str, float] = {}
    if df.empty:
        return out
    label = str(df.columns[0])
    one = len(df) == 1
    for _, row in df.iterrows():
        for c in df.columns:
            if not one and str(c) == label:
                continue
            f = _number(row[c])
            if f is None:
                continue
            key = str(c) if one else f"{label}_{row[label]}/{c}"
            out[_safe(key)] = f
    return out


def job_metrics(record: dict[str, Any], run_dir: Path) -> dict[str, float]:
    """The metrics logged for a job: its record's numeric metrics and its table's cells."""
    out = {_safe(k): f for k, v in (record.get("metrics") or {}).items() if (f := _number(v)) is not None}
    out.update(table_metrics(Path(run_dir) / "report", str(record.get("experiment") or "run")))
    return out


def log_job(client, experiment_id: str, record: dict[str, Any], run_dir: Path, *,
            parent_id: str | None = None, artifacts: bool = True) -> str:
    """Log one job (its ``job.json`` record) as an MLflow run; returns the run id."""
    from mlflow.entities import Metric, Param

    run_dir = Path(run_dir)
    tags = {"motorlab.experiment": str(record.get("experiment")), "motorlab.status": str(record.get("status")),
            "motorlab.run_dir": str(run_dir)}
    if parent_id:
        tags["mlflow.parentRunId"] = parent_id
    if record.get("error"):
        tags["motorlab.error"] = str(record["error"])[:5000]
    for stage, key in (record.get("keys") or {}).items():
        tags[_safe(f"motorlab.key.{stage}")] = str(key)
    from motorlab.pipeline.results.provenance import flatten
    from motorlab.pipeline.results.provenance import tags as prov_tags

    prov = record.get("provenance") or {}
    tags.update(prov_tags(prov))
    name = f"{run_dir.parent.name}/{run_dir.name}" if record.get("sweep") else run_dir.name
    run = client.create_run(experiment_id, tags={"mlflow.runName": name, **tags},
                            start_time=int(float(record.get("started") or 0) * 1000) or None)
    rid = run.info.run_id
    params = {_safe(k): str(v)[:6000] for k, v in flatten(prov.get("config") or {}).items()}
    params["experiment"] = str(record.get("experiment"))
    for o in record.get("overrides") or []:
        k, _, v = str(o).partition("=")
        k = k.lstrip("+~")
        if k and not k.startswith("hydra"):
            params[_safe(k)] = v[:6000]
    ts = int(float(record.get("started") or 0) * 1000)
    metrics = [Metric(k, v, ts, 0) for k, v in job_metrics(record, run_dir).items()]
    plist = [Param(k, v) for k, v in params.items()]
    for i in range(0, max(len(metrics), len(plist), 1), 100):
        client.log_batch(rid, metrics=metrics[i:i + 100], params=plist[i:i + 100])
    if artifacts and (run_dir / "report").is_dir():
        client.log_artifacts(rid, str(run_dir / "report"), artifact_path="report")
    client.set_terminated(rid, "FINISHED" if record.get("status") == "ok" else "FAILED")
    return rid


class MlflowCallback(Callback):
    """Hydra callback: each job → an MLflow run; a sweep → a parent run with nested children."""

    def __init__(self, tracking_uri: str = "sqlite:///mlflow.db", experiment_name: str | None = None,
                 artifacts: bool = True, **_: Any) -> None:
        self.uri = str(tracking_uri)
        self.experiment_name = str(experiment_name or "motorlab")
        self.artifacts = bool(artifacts)

    # -- a sweep: the parent run ------------------------------------------------------------------
    def on_multirun_start(self, config, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        client = _client(self.uri)
        eid = _experiment_id(client, self.experiment_name, self.uri)
        overrides = list(config.hydra.overrides.task)
        run = client.create_run(eid, tags={"mlflow.runName": sweep_dir.name, "motorlab.sweep": sweep_dir.name,
                                           "motorlab.run_dir": str(sweep_dir.absolute())})
        from mlflow.entities import Param

        ps = []
        for o in overrides:
            k, _, v = str(o).partition("=")
            if k and not k.lstrip("+~").startswith("hydra"):
                ps.append(Param(_safe(k.lstrip("+~")), v[:6000]))
        if ps:
            client.log_batch(run.info.run_id, params=ps)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        (sweep_dir / PARENT_FILE).write_text(json.dumps({"run_id": run.info.run_id, "experiment_id": eid,
                                                         "tracking_uri": self.uri}))

    def on_multirun_end(self, config, **kwargs: Any) -> None:
        f = Path(config.hydra.sweep.dir) / PARENT_FILE
        try:
            parent = json.loads(f.read_text())
        except (OSError, ValueError):
            return
        client = _client(self.uri)
        kids = client.search_runs([parent["experiment_id"]], f"tags.mlflow.parentRunId = '{parent['run_id']}'")
        ok = kids and all(r.info.status == "FINISHED" for r in kids)
        client.set_tag(parent["run_id"], "motorlab.jobs", str(len(kids)))
        client.set_terminated(parent["run_id"], "FINISHED" if ok else "FAILED")

    # -- every job ----------------------------------------------------------------------------------
    def on_job_end(self, config, job_return, **kwargs: Any) -> None:
        from hydra.core.hydra_config import HydraConfig

        try:
            hc = HydraConfig.get()
            run_dir = Path(hc.runtime.output_dir)
            multi = str(hc.mode) == "RunMode.MULTIRUN"
        except ValueError:
            return
        try:
            record = json.loads((run_dir / "job.json").read_text())
        except (OSError, ValueError):
            log.warning("mlflow: no job record in %s; job not logged", run_dir)
            return
        parent_id = None
        if multi:
            try:
                parent_id = json.loads((Path(hc.sweep.dir) / PARENT_FILE).read_text())["run_id"]
            except (OSError, ValueError, KeyError):
                parent_id = None
        try:
            client = _client(self.uri)
            eid = _experiment_id(client, self.experiment_name, self.uri)
            rid = log_job(client, eid, record, run_dir, parent_id=parent_id, artifacts=self.artifacts)
            log.info("mlflow: logged %s as run %s (%s)", run_dir, rid, self.uri)
        except ImportError:
            raise
        except Exception as e:  # tracking must never fail a finished job
            log.warning("mlflow: could not log %s: %s: %s", run_dir, type(e).__name__, e)

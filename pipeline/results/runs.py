"""Finding and comparing results: the store's run records as a list, a comparison table, and the
``outputs/latest`` / ``multirun/latest`` links.

Every job leaves a record (``runs/<date>-<id>.json``, and for a sweep job also
``sweeps/<sweep id>/<job>.json``; written by :func:`motorlab.pipeline.cli.app.run_job`) with ``experiment``,
``overrides``, ``status``, ``wall_s``, ``run_dir``, ``metrics``, ``keys`` and ``started``. This
module only reads them. Reading is plain JSON (1,000 records in well under the benchmark's
0.5 s budget, see ``benchmarks/runs.py``); no index is kept.
"""
from __future__ import annotations

import functools
import json
import os
import time
from pathlib import Path
from typing import Any, Iterable, cast

STATUSES = ("ok", "failed", "partial")


class RunsError(ValueError):
    """Bad input to ``runs`` / ``compare`` (the message names what is wrong and what is allowed)."""


# -- reading records -----------------------------------------------------------------------------
def read_records(store_root: Path) -> list[dict[str, Any]]:
    """Every job record under ``<store>/runs`` (unreadable files are skipped), newest first."""
    d = os.path.join(store_root, "runs")
    out = []
    try:
        names = os.listdir(d)
    except OSError:
        return []
    for n in names:
        if not n.endswith(".json"):
            continue
        try:
            with open(os.path.join(d, n), "rb") as f:
                r = json.loads(f.read())
        except (OSError, ValueError):
            continue
        if isinstance(r, dict):
            r["_record"] = n
            out.append(r)
    out.sort(key=lambda r: (-float(r.get("started") or 0), r["_record"]))
    return out


def override_map(overrides: Iterable[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for o in overrides or []:
        k, _, v = str(o).partition("=")
        out[k.lstrip("+~")] = v
    return out


@functools.lru_cache(maxsize=4096)
def _parse(v: str) -> Any:
    import yaml

    try:
        return yaml.safe_load(v)
    except Exception:
        return v


class Defaults:
    """An experiment's composed defaults (values and config-group choices), composed once per
    experiment and remembered, so "the overrides that differ from the experiment's defaults" can
    be told without re-composing for every record."""

    def __init__(self, cache_file: Path | None = None) -> None:
        self._cache: dict[tuple, tuple[dict[str, Any], dict[str, Any]] | None] = {}
        self._file = cache_file
        self._disk: dict[str, Any] = {}
        self._dirty = False
        self._stamp = ""
        if cache_file is not None:
            self._stamp = _conf_stamp()
            try:
                d = json.loads(Path(cache_file).read_text())
                if d.get("conf") == self._stamp:
                    self._disk = d.get("defaults", {})
            except (OSError, ValueError, AttributeError):
                pass

    def get(self, experiment: str | None, groups: tuple[str, ...] = ()) -> tuple[dict[str, Any], dict[str, Any]] | None:
        exp = experiment or ""
        key = (exp, groups)
        if key not in self._cache:
            dk = json.dumps([exp, list(groups)])
            if dk in self._disk:
                v = self._disk[dk]
                self._cache[key] = (v[0], v[1]) if v else None
            else:
                got = self._cache[key] = self._compose(exp, groups)
                self._disk[dk] = list(got) if got else None
                self._dirty = True
        return self._cache[key]

    def save(self) -> None:
        """Write the composed defaults beside the records (keyed by the conf files' sizes and
        times, so an edited config is composed afresh); a read-only store is left alone."""
        if self._file is None or not self._dirty:
            return
        try:
            self._file.parent.mkdir(parents=True, exist_ok=True)
            tmp = self._file.with_name(f".{self._file.name}.{os.getpid()}")
            tmp.write_text(json.dumps({"conf": self._stamp, "defaults": self._disk}, default=str))
            os.replace(tmp, self._file)
            self._dirty = False
        except OSError:
            pass

    def for_overrides(self, overrides: list[str]) -> tuple[dict[str, Any], dict[str, Any]] | None:
        """Defaults under a record's config-group choices (``learner=rf``: rf's own defaults)."""
        m = override_map(overrides)
        base = self.get(m.get("experiment"))
        if base is None:
            return None
        groups = tuple(sorted(f"{k}={v}" for k, v in m.items() if k in base[1] and k != "experiment"))
        return self.get(m.get("experiment"), groups) if groups else base

    @staticmethod
    def _compose(exp: str, groups: tuple[str, ...] = ()) -> tuple[dict[str, Any], dict[str, Any]] | None:
        try:
            from omegaconf import OmegaConf

            from motorlab.pipeline.config.compose import compose, job_config

            cfg = compose(([f"experiment={exp}"] if exp else []) + list(groups), with_hydra=True)
            choices = cast(dict[str, Any], OmegaConf.to_container(cfg.hydra.runtime.choices, resolve=False) or {})
            plain = cast(dict[str, Any], OmegaConf.to_container(job_config(cfg, resolve=False), resolve=False))
            return plain, choices
        except Exception:  # an experiment this checkout no longer has: keep every override
            return None


def _conf_stamp() -> str:
    import hashlib

    from motorlab.pipeline.core.paths import conf_dir

    h = hashlib.sha256()
    root = conf_dir()
    for dp, dns, fns in sorted(os.walk(root)):
        dns.sort()
        for fn in sorted(fns):
            try:
                st = os.stat(os.path.join(dp, fn))
            except OSError:
                continue
            h.update(f"{os.path.relpath(os.path.join(dp, fn), root)}|{st.st_size}|{st.st_mtime_ns}\n".encode())
    return f"{root}|{h.hexdigest()}"


def defaults_for(store_root: Path) -> Defaults:
    """A :class:`Defaults` remembered in ``<store>/indexes/run-defaults.json``."""
    return Defaults(Path(store_root) / "indexes" / "run-defaults.json")


def _lookup(d: Any, path: str) -> tuple[bool, Any]:
    for part in path.split("."):
        if isinstance(d, dict) and part in d:
            d = d[part]
        else:
            return False, None
    return True, d


def differing_overrides(overrides: list[str], defaults: Defaults | None) -> list[str]:
    """``overrides`` less ``experiment=…``, Hydra's own, and those equal to the experiment's
    composed default (a group choice or a value)."""
    m = override_map(overrides)
    exp = m.get("experiment")
    got = defaults.get(exp) if defaults is not None else None
    out = []
    for o in overrides or []:
        k, _, v = str(o).partition("=")
        key = k.lstrip("+~")
        if key == "experiment" or key.startswith("hydra"):
            continue
        if got is not None and not k.startswith(("+", "~")):
            plain, choices = got
            if key in choices and str(choices[key]) == v:
                continue
            found, dv = _lookup(plain, key)
            if found and not isinstance(dv, (dict, list)) and dv == _parse(v):
                continue
        out.append(o)
    return out


# -- the run list --------------------------------------------------------------------------------
def _when(t: float | None) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(t)) if t else "?"


def list_runs(store_root: Path, *, experiment: str | None = None, status: str | None = None,
              defaults: Defaults | None = None, records: list[dict] | None = None) -> list[dict[str, Any]]:
    """One entry per single run and per sweep, newest first.

    Each entry: ``kind`` ("run" | "sweep"), ``id`` (record name or sweep id), ``started``,
    ``time``, ``experiment``, ``overrides`` (those differing from the experiment's defaults; for a
    sweep, swept keys as ``k=a,b,…``), ``status`` (a sweep: "ok", "failed" if every job failed,
    else "partial"), ``jobs``, ``failed``, ``wall_s`` (a sweep: summed), ``dir`` and ``report``.
    """
    if status is not None and status not in STATUSES:
        raise RunsError(f"--status {status!r}: allowed values are {', '.join(STATUSES)}")
    recs = read_records(store_root) if records is None else records
    own = defaults is None
    if defaults is None:
        defaults = defaults_for(store_root)
    singles: list[Any] = []
    sweeps: dict[str, Any] = {}
    for r in recs:
        if r.get("sweep"):
            sweeps.setdefault(str(r["sweep"]), []).append(r)
        else:
            singles.append(r)
    out = [_run_entry(r, defaults) for r in singles]
    out += [_sweep_entry(sid, jobs, defaults) for sid, jobs in sweeps.items()]
    out.sort(key=lambda e: -float(e.get("started") or 0))
    if own:
        defaults.save()
    if experiment is not None:
        out = [e for e in out if e["experiment"] == experiment]
    if status is not None:
        out = [e for e in out if e["status"] == status]
    return out


def _run_entry(r: dict[str, Any], defaults: Defaults) -> dict[str, Any]:
    """:func:`list_runs`'s entry for a single run's record."""
    rd = r.get("run_dir") or ""
    return {"kind": "run", "id": r.get("_record", ""), "started": r.get("started"),
            "time": _when(r.get("started")), "experiment": r.get("experiment", "?"),
            "overrides": differing_overrides(r.get("overrides", []), defaults),
            "status": r.get("status", "?"), "jobs": 1, "failed": int(r.get("status") != "ok"),
            "wall_s": r.get("wall_s"), "dir": rd, "objective": r.get("objective"),
            "metrics": scalar_metrics(r),
            "report": os.path.join(rd, "report") if rd else "", "error": r.get("error")}


def _sweep_entry(sid: str, jobs: list[dict[str, Any]], defaults: Defaults) -> dict[str, Any]:
    """:func:`list_runs`'s entry for a sweep's job records: swept keys show every value, fixed
    ones only when not the default."""
    jobs.sort(key=lambda r: r.get("job", 0))
    raw = [{k: v for k, v in override_map(j.get("overrides", [])).items()
            if k != "experiment" and not k.startswith("hydra")} for j in jobs]
    differ = {k for j in jobs for k in override_map(differing_overrides(j.get("overrides", []), defaults))}
    keys = list(dict.fromkeys(k for m in raw for k in m))
    ov = []
    for k in keys:
        vals = list(dict.fromkeys(m.get(k, "(default)") for m in raw))
        if len(vals) > 1 or k in differ:
            ov.append(f"{k}={','.join(vals)}")
    n_bad = sum(j.get("status") != "ok" for j in jobs)
    st = "ok" if n_bad == 0 else "failed" if n_bad == len(jobs) else "partial"
    rd = jobs[0].get("run_dir") or ""
    sd = str(Path(rd).parent) if rd else ""
    walls = [float(j["wall_s"]) for j in jobs if isinstance(j.get("wall_s"), (int, float))]
    return {"kind": "sweep", "id": sid, "started": min(float(j.get("started") or 0) for j in jobs),
            "time": _when(min(float(j.get("started") or 0) for j in jobs)),
            "experiment": jobs[0].get("experiment", "?"), "overrides": ov, "status": st,
            "jobs": len(jobs), "failed": n_bad, "wall_s": sum(walls) if walls else None,
            "objective": _best_objective(jobs), "metrics": {},
            "dir": sd, "report": str(Path(sd) / "report") if sd else "", "error": None}


def scalar_metrics(r: dict[str, Any]) -> dict[str, Any]:
    """A job record's numeric metrics (a one-row table's columns)."""
    return {str(k): v for k, v in (r.get("metrics") or {}).items()
            if isinstance(v, (int, float)) and not isinstance(v, bool)}


def _best_objective(jobs: list[dict[str, Any]]) -> float | None:
    """A sweep's lowest objective over its jobs (None when no job has one)."""
    vals = [float(j["objective"]) for j in jobs
            if isinstance(j.get("objective"), (int, float)) and j["objective"] == j["objective"]]
    return min(vals) if vals else None


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _metrics_cell(m: dict[str, Any], limit: int = 4) -> str:
    items = [f"{k}={_fmt(v)}" for k, v in list(m.items())[:limit]]
    return " ".join(items) + (f" (+{len(m) - limit})" if len(m) > limit else "") if items else "-"


def format_runs(entries: list[dict[str, Any]]) -> str:
    """The run list as aligned text lines (a header, then one line per run or sweep): when, what,
    status, wall time, the objective (a sweep: its best), the metrics, the overrides, the report."""
    rows = [("time", "kind", "experiment", "status", "wall_s", "objective", "metrics", "overrides", "report")]
    for e in entries:
        st = e["status"] if e["kind"] == "run" else f"{e['status']} ({e['jobs'] - e['failed']}/{e['jobs']} ok)"
        w = f"{e['wall_s']:.1f}" if isinstance(e.get("wall_s"), (int, float)) else "-"
        obj = e.get("objective")
        rows.append((e["time"], e["kind"], str(e["experiment"]), st, w,
                     _fmt(obj) if isinstance(obj, (int, float)) else "-", _metrics_cell(e.get("metrics") or {}),
                     " ".join(e["overrides"]) or "-", e["report"] or "-"))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r[:-1], widths)) + "  " + r[-1] for r in rows)


# -- compare ---------------------------------------------------------------------------------------
def _job_record(run_dir: Path) -> dict[str, Any] | None:
    f = Path(run_dir) / "job.json"
    try:
        r = json.loads(f.read_text())
    except (OSError, ValueError):
        return None
    r.pop("traceback", None)
    return r if isinstance(r, dict) else None


def records_for(what: str, store_root: Path, records: list[dict] | None = None) -> list[dict[str, Any]]:
    """The job records a RUN argument names: a run directory (its ``job.json``), a sweep directory
    (every job directory in it), a sweep id, or a run record's name in the store."""
    p = Path(what)
    if p.is_dir():
        if (p / "job.json").is_file():
            r = _job_record(p)
            return [r] if r else []
        jobs = sorted((d for d in p.iterdir() if d.is_dir() and (d / "job.json").is_file()),
                      key=lambda d: (len(d.name), d.name))
        recs = [r for r in (_job_record(d) for d in jobs) if r]
        if recs:
            return recs
        if p.name != "report":
            sid = p.name
            recs = _sweep_from_store(store_root, sid)
            if recs:
                return recs
        raise RunsError(f"{what}: a directory, but neither a run directory (with job.json) nor a "
                        f"sweep directory (with job directories)")
    recs = _sweep_from_store(store_root, what)
    if recs:
        return recs
    allrecs = read_records(store_root) if records is None else records
    hit = [r for r in allrecs if r.get("_record", "").startswith(what)
           or str(r.get("run_dir", "")).rstrip("/").endswith(what.rstrip("/"))]
    if len(hit) == 1:
        return hit
    raise RunsError(f"{what!r}: not a run directory, a sweep directory, a sweep id or a run record "
                    f"in {store_root} ({len(hit)} records match)")


def _sweep_from_store(store_root: Path, sid: str) -> list[dict[str, Any]]:
    d = Path(store_root) / "sweeps" / sid
    if not d.is_dir() or "/" in sid:
        return []
    out = []
    for f in sorted(d.glob("*.json")):
        try:
            out.append(json.loads(f.read_text()))
        except (OSError, ValueError):
            continue
    return out


def _numeric(v: Any) -> Any:
    if isinstance(v, str):
        p = _parse(v)
        if isinstance(p, (int, float)) and not isinstance(p, bool):
            return p
    return v


def _parameters(records: list[dict[str, Any]], defaults: Defaults) -> tuple[list[str], list[dict[str, Any]]]:
    """The parameters to compare and each record's values: the composed configs flattened when
    every record has one (group choices such as ``learner=rf`` first), else the command-line
    overrides, a missing one filled with the experiment's default."""
    maps = []
    for r in records:
        m = override_map(r.get("overrides", []))
        m.pop("experiment", None)
        maps.append({k: v for k, v in m.items() if not k.startswith("hydra")})
    keys = list(dict.fromkeys(k for m in maps for k in m))

    def default_of(r: dict, k: str) -> Any:
        got = defaults.for_overrides(r.get("overrides", []))
        if got is None:
            return None
        plain, choices = got
        if k in choices:
            return choices[k]
        found, v = _lookup(plain, k)
        return v if found and not isinstance(v, (dict, list)) else None

    filled = [{k: (_numeric(m[k]) if k in m else default_of(r, k)) for k in keys} for r, m in zip(records, maps)]
    composed = [((r.get("provenance") or {}).get("config")) for r in records]
    if all(isinstance(c, dict) for c in composed):   # diff the composed parameters
        from motorlab.pipeline.results.provenance import flatten

        flat = [{k: _numeric(v) for k, v in flatten(c).items() if k not in ("store",)} for c in composed]
        flat_keys = list(dict.fromkeys(k for f in flat for k in f))
        choices = [k for k in keys if not any(k in f for f in flat)]   # group choices: learner=rf
        keys = choices + flat_keys
        filled = [{**{k: o.get(k) for k in choices}, **{k: f.get(k) for k in flat_keys}}
                  for o, f in zip(filled, flat)]
    return keys, filled


def _numeric_columns(df):
    """Columns whose values are all numbers (ignoring missing ones) as numeric dtype."""
    import pandas as pd

    for c in df.columns:
        if c in ("run", "experiment", "status"):
            continue
        vals = [v for v in df[c] if v is not None and not (isinstance(v, float) and v != v)]
        if vals and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            df[c] = pd.to_numeric(df[c])
    return df


def compare_table(records: list[dict[str, Any]], *, sort: str | None = None,
                  defaults: Defaults | None = None):
    """One row per job record: ``run`` (its directory's name, a sweep job as ``<sweep>/<job>``),
    ``experiment`` (only if it differs), the parameters that differ between the rows (a row
    without that override gets the experiment's default), ``status`` and every scalar table
    metric. Columns whose values are all numbers are numeric. ``sort``: a column name (ascending;
    missing values last)."""
    import pandas as pd

    if not records:
        raise RunsError("compare: no runs to compare")
    keys, filled = _parameters(records, defaults if defaults is not None else Defaults())
    differ = [k for k in keys if len({json.dumps(f[k], sort_keys=True, default=str) for f in filled}) > 1]
    exps = {str(r.get("experiment")) for r in records}
    rows = []
    for r, f in zip(records, filled):
        rd = Path(str(r.get("run_dir") or "?"))
        row: dict[str, Any] = {"run": f"{rd.parent.name}/{rd.name}" if r.get("sweep") else rd.name}
        if len(exps) > 1:
            row["experiment"] = r.get("experiment")
        row.update({k: f[k] for k in differ})
        row["status"] = r.get("status", "?")
        for k, v in (r.get("metrics") or {}).items():
            if isinstance(v, (int, float, str, bool)) or v is None:
                row[k] = v
        rows.append(row)
    df = _numeric_columns(pd.DataFrame(rows))
    if sort is not None:
        if sort not in df.columns:
            raise RunsError(f"--sort {sort!r}: not a column (columns: {', '.join(map(str, df.columns))})")
        df = df.sort_values(sort, kind="stable", na_position="last").reset_index(drop=True)
    return df


def select_records(store_root: Path, runs: list[str], *, experiment: str | None = None,
                   last: int | None = None) -> list[dict[str, Any]]:
    """The records ``compare`` compares: those the RUN arguments name, or the last N jobs (sweep
    jobs counted one by one) of ``experiment``, oldest first."""
    if last is not None and last < 1:
        raise RunsError(f"--last {last}: expected a positive number of runs")
    if runs and experiment:
        raise RunsError("compare takes RUN arguments or --experiment NAME, not both")
    if runs:
        allrecs = None
        out = []
        for w in runs:
            if not Path(w).is_dir() and allrecs is None:
                allrecs = read_records(store_root)
            out.extend(records_for(w, store_root, allrecs))
        return out[-last:] if last else out
    if not experiment:
        raise RunsError("compare needs RUN arguments (run or sweep directories, sweep ids) or --experiment NAME")
    recs = [r for r in read_records(store_root) if r.get("experiment") == experiment]
    if not recs:
        raise RunsError(f"no runs of experiment {experiment!r} recorded in {store_root}")
    recs = recs[:last] if last else recs
    return list(reversed(recs))


def compare(store_root: Path, runs: list[str], *, experiment: str | None = None, last: int | None = None,
            sort: str | None = None):
    """``motorlab compare``: :func:`select_records` then :func:`compare_table` (defaults
    remembered in the store)."""
    d = defaults_for(store_root)
    df = compare_table(select_records(store_root, runs, experiment=experiment, last=last), sort=sort, defaults=d)
    d.save()
    return df


# -- latest links -----------------------------------------------------------------------------------
def link_latest(run_dir: Path, sweep_dir: Path | None = None, cwd: Path | None = None) -> Path | None:
    """Point ``<top>/latest`` at the newest run directory (``outputs/latest``), or for a sweep job
    at its sweep directory (``multirun/latest``). ``<top>`` is the first component of the
    directory relative to ``cwd`` (the directory two levels up when it is elsewhere). The link is
    relative and replaced atomically; an existing non-link ``latest`` is left alone."""
    target = Path(sweep_dir if sweep_dir is not None else run_dir).absolute()
    here = Path(cwd or os.getcwd()).absolute()
    try:
        rel = target.relative_to(here)
        top = here / rel.parts[0] if len(rel.parts) > 1 else target.parent
    except ValueError:
        top = target.parents[1] if len(target.parents) > 1 else target.parent
    link = top / "latest"
    try:
        if link.exists() and not link.is_symlink():
            return None
        tmp = top / f".latest-{os.getpid()}-{time.monotonic_ns()}"
        os.symlink(os.path.relpath(target, top), tmp)
        os.replace(tmp, link)
        return link
    except OSError:
        return None


# -- show for directories -----------------------------------------------------------------------------
def show_dir(p: Path, store_root: Path) -> str:
    """What ``motorlab show DIR`` prints for a run directory (its report tables) or a sweep
    directory (its sweep table, or the comparison of its jobs)."""
    import pandas as pd

    rep = p / "report"
    tables = sorted(rep.glob("*.parquet")) if rep.is_dir() else []
    parts = []
    for t in tables:
        df = pd.read_parquet(t)
        parts.append(f"== {t.relative_to(p)}\n{df.to_string(index=False)}")
    if parts:
        return "\n".join(parts)
    recs = records_for(str(p), store_root)
    return compare_table(recs).to_string(index=False)

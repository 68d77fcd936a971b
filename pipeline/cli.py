"""``motorlab`` command line: run, plan, verify, gc, show."""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path
from typing import Any

log = logging.getLogger("motorlab")

USAGE = """usage: motorlab COMMAND [options] [overrides]

commands:
  run [-m] [overrides]        run an experiment (Hydra override syntax; -m for a sweep)
  plan [--json|--dot|--mermaid] [overrides]   per stage: cached or run, and why (or the graph)
  verify [--repair] [--store PATH]   check every store entry (exit 1 if any is bad)
  gc [--yes] [--keep-days N] [--store PATH]   remove entries unreachable from recent runs and pins
  pin NAME [overrides]        pin the keys of a run (GC roots)
  show [--sweep ID | KEY | FILE | DIR] [--store PATH]   print a stored table (DIR: a run or sweep directory)
  export --to FILE [overrides]   pack the store entries a run needs (for CI caches)
  import FILE [--store PATH]     unpack a pack after verifying every digest (all or nothing)
  key [overrides]             one digest of every stage key of a run (a CI cache key)
  runs [--experiment NAME] [--status S] [--json]   list recorded runs and sweeps, newest first
  compare RUN... | --experiment NAME [--last N] [--sort COL] [--out DIR]   one table across runs
"""


def _err(msg: str, logpath: str | None = None) -> int:
    print(f"motorlab: error: {msg}" + (f" (log: {logpath})" if logpath else ""), file=sys.stderr)
    return 2 if logpath is None else 1


def _setup_logging(verbose: bool = False) -> None:
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, stream=sys.stderr,
                            format="[%(asctime)s][%(name)s][%(levelname)s] - %(message)s")


# -- pre-validation: nothing is written for a bad config ----------------------------------------
def _job_overrides(overrides: list[str], multirun: bool) -> list[list[str]]:
    user = [o for o in overrides if not o.lstrip("+~").startswith("hydra")]
    if not multirun:
        return [user]
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(user)
    batches = BasicSweeper.split_arguments(parsed, None)
    return [job for batch in batches for job in batch]


def prevalidate(overrides: list[str], multirun: bool) -> int:
    """Compose and validate every job's config; returns the number of jobs. Raises on error."""
    from pipeline.app import build, compose, to_plain

    jobs = _job_overrides(overrides, multirun)
    for job in jobs:
        build(to_plain(compose(job)), job)
    return len(jobs)


def _friendly(e: BaseException) -> str:
    lines = [ln.strip() for ln in str(e).strip().splitlines() if ln.strip()]
    msg = " ".join(lines[:3]) if lines else repr(e)
    return msg if isinstance(e, ValueError) and type(e).__name__ in ("ConfigError", "GraphError") \
        else f"{type(e).__name__}: {msg}"


# -- run ------------------------------------------------------------------------------------------
def cmd_run(argv: list[str]) -> int:
    multirun = False
    overrides = []
    for a in argv:
        if a in ("-m", "--multirun"):
            multirun = True
        else:
            overrides.append(a)
    _setup_logging()
    try:
        n_jobs = prevalidate(overrides, multirun)
    except Exception as e:
        return _err(_friendly(e))
    import hydra

    from pipeline.app import MotorlabCallback, finish_sweep, make_store, run_job
    from pipeline.paths import conf_dir

    failed_single: dict[str, Any] = {}

    def task(cfg):
        try:
            return run_job(cfg)
        except Exception as e:
            from hydra.core.hydra_config import HydraConfig

            hc = HydraConfig.get()
            logpath = str(Path(hc.runtime.output_dir) / f"{hc.job.name}.log")
            import traceback as tb

            try:  # the full traceback goes to the job's log file only; the console gets one line
                with open(logpath, "a") as f:
                    f.write("".join(tb.format_exception(e)))
            except OSError:
                pass
            if str(hc.mode) == "RunMode.MULTIRUN":
                raise
            failed_single["msg"] = _friendly(e)
            failed_single["log"] = logpath
            return None

    sys.argv = ["motorlab"] + (["-m"] if multirun else []) + overrides
    main = hydra.main(version_base=None, config_path=str(conf_dir()), config_name="config")(task)
    code = 0
    try:
        main()
    except SystemExit as e:
        code = int(e.code or 0) if not isinstance(e.code, str) else 1
    except Exception as e:
        code = 1
        print(f"motorlab: error: {_friendly(e)}", file=sys.stderr)
    if failed_single:
        return _err(failed_single["msg"], failed_single["log"])
    if multirun and MotorlabCallback.last_sweep:
        sweep_dir = Path(MotorlabCallback.last_sweep["dir"])
        store = make_store({"store": MotorlabCallback.last_sweep["store"]})
        df, failed = finish_sweep(sweep_dir, store)
        if df is not None:
            print(f"sweep table: {sweep_dir / 'report'} ({len(df)} rows)", file=sys.stderr)
        for r in failed:
            print(f"motorlab: job {r.get('job')} ({' '.join(r.get('overrides', []))}) failed: "
                  f"{r.get('error', '?')} (log: {r.get('run_dir')})", file=sys.stderr)
        if failed or (df is not None and len(df) < n_jobs):
            code = code or 1
    return code


# -- plan -----------------------------------------------------------------------------------------
def cmd_plan(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="motorlab plan")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--dot", action="store_true", help="print the stage graph as Graphviz DOT")  # issue 16
    ap.add_argument("--mermaid", action="store_true", help="print the stage graph as Mermaid")  # issue 16
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args(argv)
    _setup_logging()
    try:
        from pipeline.app import build, compose, to_plain

        graph, engine, targets = build(to_plain(compose(a.overrides)), a.overrides)
        items = engine.plan(targets)
    except Exception as e:
        return _err(_friendly(e))
    if a.dot or a.mermaid:  # issue 16 hook
        from pipeline.drawgraph import to_dot, to_mermaid

        print((to_dot if a.dot else to_mermaid)(graph, items))
        return 0
    if a.json:
        print(json.dumps({"stages": [i.as_json() for i in items]}, indent=1))
    else:
        for i in items:
            print(f"{i.status:6s} {i.stage:40s} {i.key[:12]}  {i.reason}")
    return 0


def cmd_key(argv: list[str]) -> int:
    """One digest of all plan keys: a CI cache key."""
    from pipeline.app import build, compose, to_plain
    import hashlib

    try:
        graph, engine, targets = build(to_plain(compose(argv)), argv)
    except Exception as e:
        return _err(_friendly(e))
    keys = [engine.key(n) for n in graph.needed(targets)]
    print(hashlib.sha256("\n".join(keys).encode()).hexdigest())
    return 0


# -- verify / gc / show ----------------------------------------------------------------------------
def _store(path: str | None):
    from pipeline.paths import default_store
    from pipeline.store import Store

    return Store(Path(path) if path else default_store())


def cmd_verify(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="motorlab verify")
    ap.add_argument("--store")
    ap.add_argument("--repair", action="store_true", help="quarantine bad entries")
    a = ap.parse_args(argv)
    _setup_logging()
    from pipeline.store import CorruptEntry

    store = _store(a.store)
    bad = 0
    n = 0
    for key in list(store.keys()):
        n += 1
        try:
            store.check(key, full=True)
        except CorruptEntry as e:
            bad += 1
            print(f"BAD {key} stage={e.stage}: {e.reason}")
            if a.repair:
                store.quarantine(key, e.reason)
        except Exception as e:
            bad += 1
            print(f"BAD {key} stage=?: {type(e).__name__}: {e}")
            if a.repair:
                store.quarantine(key, str(e))
    tmp = store.root / "tmp"
    left = list(tmp.iterdir()) if tmp.is_dir() else []
    print(f"checked {n} entries in {store.root}: {bad} bad{' (quarantined)' if a.repair and bad else ''}; "
          f"{len(left)} temp leftover(s)")
    return 1 if bad and not a.repair else 0


def _reachable(store, keep_days: float) -> set[str]:
    roots: set[str] = set()
    now = time.time()
    for sub in ("runs", "sweeps"):
        d = store.root / sub
        for f in d.rglob("*.json") if d.is_dir() else []:
            try:
                if now - f.stat().st_mtime > keep_days * 86400:
                    continue
                roots.update(json.loads(f.read_text()).get("keys", {}).values())
            except (OSError, ValueError):
                continue
    pins = store.root / "pins"
    for f in pins.iterdir() if pins.is_dir() else []:
        roots.update(k for k in f.read_text().split() if k)
    locks = store.root / "locks"
    for f in locks.glob("*.lease") if locks.is_dir() else []:
        roots.add(f.name.split(".")[0])
    # recent manifests (committed during a running sweep) are roots too
    for key in store.keys():
        try:
            if now - store._man(key).stat().st_mtime < 3600:
                roots.add(key)
        except OSError:
            pass
    seen: set[str] = set()
    todo = list(roots)
    while todo:
        k = todo.pop()
        if k in seen:
            continue
        seen.add(k)
        try:
            m = store.manifest(k)
        except Exception:
            m = None
        if not m:
            continue
        for v in (m.get("components", {}).get("inputs") or {}).values():
            todo.extend(v if isinstance(v, list) else [v])
        todo.extend(m.get("chunks", []))   # a sharded stage's chunks stay with it
    return seen


def cmd_gc(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="motorlab gc")
    ap.add_argument("--store")
    ap.add_argument("--yes", action="store_true", help="really delete (default: dry run)")
    ap.add_argument("--keep-days", type=float, default=30.0, help="runs newer than this are roots")
    a = ap.parse_args(argv)
    store = _store(a.store)
    live = _reachable(store, a.keep_days)
    dead = [k for k in store.keys() if k not in live]
    referenced: set[str] = set()
    for k in live:
        try:
            m = store.manifest(k)
        except Exception:
            m = None
        for o in (m or {}).get("outputs", []):
            referenced.add(o["digest"])
    objs = []
    od = store.root / "objects"
    now = time.time()
    for f in od.rglob("*") if od.is_dir() else []:
        if f.is_file() and f.name not in referenced and now - f.stat().st_mtime > 3600:
            objs.append(f)
    size = sum(f.stat().st_size for f in objs)
    verb = "removed" if a.yes else "would remove"
    if a.yes:
        now = time.time()
        for k in dead:
            try:  # something may have used it since marking: recent entries stay
                if now - store._man(k).stat().st_mtime < 3600:
                    continue
            except OSError:
                continue
            store.remove(k)
        for f in objs:
            try:
                if time.time() - f.lstat().st_mtime < 3600:
                    continue
            except OSError:
                continue
            f.unlink(missing_ok=True)
    print(f"{verb} {len(dead)} unreachable entr{'y' if len(dead) == 1 else 'ies'} and {len(objs)} "
          f"object(s), {size / 1e6:.1f} MB; kept {len(live)} reachable entries"
          + ("" if a.yes else " (dry run; pass --yes)"))
    return 0


def cmd_pin(argv: list[str]) -> int:
    if not argv:
        return _err("pin needs a NAME")
    name, overrides = argv[0], argv[1:]
    from pipeline.app import build, compose, to_plain

    graph, engine, targets = build(to_plain(compose(overrides)), overrides)
    keys = [engine.key(n) for n in graph.needed(targets)]
    p = engine.store.root / "pins" / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("\n".join(keys) + "\n")
    print(f"pinned {len(keys)} keys as {name}")
    return 0


def cmd_show(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="motorlab show")
    ap.add_argument("what", nargs="?", help="a key (prefix), a table file, or nothing with --sweep")
    ap.add_argument("--sweep", help="sweep id (the sweep directory's name): rebuild its table")
    ap.add_argument("--store")
    a = ap.parse_args(argv)
    import pandas as pd

    pd.set_option("display.width", 200)
    pd.set_option("display.max_columns", 50)
    store = _store(a.store)
    if a.sweep:
        from pipeline.app import sweep_records, sweep_table

        recs = sweep_records(store, a.sweep)
        if not recs:
            return _err(f"no job records for sweep {a.sweep!r} in {store.root}")
        print(sweep_table(recs).to_string(index=False))
        return 0
    if not a.what:
        return _err("show needs a key, a table file, or --sweep ID")
    p = Path(a.what)
    if p.is_dir():  # issue 16 hook: run and sweep directories
        from pipeline.runs import RunsError, show_dir

        try:
            print(show_dir(p, store.root))
        except RunsError as e:
            return _err(str(e))
        return 0
    if p.is_file():
        df = pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p)
        print(df.to_string(index=False))
        return 0
    matches = [k for k in store.keys() if k.startswith(a.what)]
    if len(matches) != 1:
        return _err(f"{a.what!r} matches {len(matches)} store keys (need exactly one)")
    v = store.load(matches[0])
    if isinstance(v, pd.DataFrame):
        print(v.to_string(index=False))
    elif isinstance(v, dict):
        for k, x in v.items():
            if isinstance(x, pd.DataFrame):
                print(f"== {k}\n{x.to_string(index=False)}")
            elif hasattr(x, "shape"):
                print(f"== {k}: array {x.dtype} {x.shape}")
            elif isinstance(x, bytes):
                print(f"== {k}: {len(x)} bytes")
            else:
                print(f"== {k}: {json.dumps(x, default=str)[:500]}")
    else:
        print(v)
    return 0


def cmd_export(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="motorlab export")
    ap.add_argument("--to", required=True, help="pack file to write (.tar.gz)")
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args(argv)
    from pipeline import canonical
    from pipeline.app import build, compose, to_plain
    from pipeline.pack import export

    try:
        plain = to_plain(compose(a.overrides))
        graph, engine, targets = build(plain, a.overrides)
        keys = [engine.key(n) for n in graph.needed(targets)]
        if graph.report:
            keys.append(canonical.digest({"render_of": engine.key(graph.report),
                                          "name": plain.get("name") or "run", "v": 1}))
        missing = [n for n in graph.needed(targets) if engine.store.manifest(engine.key(n)) is None]
        info = export(engine.store, keys, Path(a.to))
    except Exception as e:
        return _err(_friendly(e))
    print(f"exported {info['entries']} entries ({info['files']} files, {info['bytes'] / 1e6:.1f} MB) to {a.to}"
          + (f"; {len(missing)} stage(s) not in the store: {', '.join(missing)}" if missing else ""))
    return 0


def cmd_import(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="motorlab import")
    ap.add_argument("pack")
    ap.add_argument("--store")
    a = ap.parse_args(argv)
    from pipeline.pack import PackError, import_pack

    try:
        info = import_pack(_store(a.store), Path(a.pack))
    except (PackError, OSError) as e:
        return _err(f"import refused, nothing imported: {e}")
    print(f"imported {info['entries']} entries ({info['added']} new, {info['objects']} objects), all digests verified")
    return 0


# -- issue 16: runs / compare (pipeline.runs) ------------------------------------------------------
def cmd_runs(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="motorlab runs")
    ap.add_argument("--experiment")
    ap.add_argument("--status", help="ok, failed or partial (a sweep with some failed jobs)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--store")
    a = ap.parse_args(argv)
    from pipeline.runs import RunsError, format_runs, list_runs

    try:
        entries = list_runs(_store(a.store).root, experiment=a.experiment, status=a.status)
    except RunsError as e:
        return _err(str(e))
    print(json.dumps(entries, indent=1, default=str) if a.json else format_runs(entries))
    return 0


def cmd_compare(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="motorlab compare")
    ap.add_argument("runs", nargs="*", help="run or sweep directories, sweep ids, run record names")
    ap.add_argument("--experiment")
    ap.add_argument("--last", type=int)
    ap.add_argument("--sort")
    ap.add_argument("--out", help="directory to write <name>.csv/.md/.parquet into")
    ap.add_argument("--name", default="compare")
    ap.add_argument("--store")
    a = ap.parse_args(argv)
    from pipeline.runs import RunsError, compare

    try:
        df = compare(_store(a.store).root, a.runs, experiment=a.experiment, last=a.last, sort=a.sort)
    except RunsError as e:
        return _err(str(e))
    if a.out:
        from pipeline.app import write_table

        files = write_table(df, Path(a.out), a.name)
        print(f"comparison table: {', '.join(map(str, files))} ({len(df)} rows)", file=sys.stderr)
    import pandas as pd

    with pd.option_context("display.width", 200, "display.max_columns", 50):
        print(df.to_string(index=False))
    return 0


COMMANDS = {"run": cmd_run, "export": cmd_export, "import": cmd_import, "plan": cmd_plan, "verify": cmd_verify, "gc": cmd_gc,
            "show": cmd_show, "pin": cmd_pin, "key": cmd_key,
            "runs": cmd_runs, "compare": cmd_compare}  # runs/compare: issue 16


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(USAGE)
        return 0
    cmd = argv[0]
    if cmd not in COMMANDS:
        return _err(f"unknown command {cmd!r} (commands: {', '.join(COMMANDS)})")
    return COMMANDS[cmd](argv[1:])


if __name__ == "__main__":
    sys.exit(main())

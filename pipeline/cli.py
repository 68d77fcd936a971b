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
  plan [--json] [overrides]   per stage: cached or run, and why
  verify [--repair] [--store PATH]   check every store entry (exit 1 if any is bad)
  gc [--yes] [--keep-days N] [--store PATH]   remove entries unreachable from recent runs and pins
  pin NAME [overrides]        pin the keys of a run (GC roots)
  show [--sweep ID | KEY | FILE] [--store PATH]   print a stored table
  export --to FILE [overrides]   pack the store entries a run needs (for CI caches)
  import FILE [--store PATH]     unpack a pack after verifying every digest (all or nothing)
  key [overrides]             one digest of every stage key of a run (a CI cache key)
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
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args(argv)
    _setup_logging()
    try:
        from pipeline.app import build, compose, to_plain

        graph, engine, targets = build(to_plain(compose(a.overrides)), a.overrides)
        items = engine.plan(targets)
    except Exception as e:
        return _err(_friendly(e))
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
    """The store named by --store or MOTORLAB_STORE; StoreError if that path is not a directory."""
    from pipeline.paths import default_store
    from pipeline.store import Store, StoreError

    p = Path(path) if path else default_store()
    if os.path.lexists(p) and not p.is_dir():
        raise StoreError(f"store {p} is not a directory (check --store / MOTORLAB_STORE)")
    return Store(p)


def cmd_verify(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="motorlab verify")
    ap.add_argument("--store")
    ap.add_argument("--repair", action="store_true", help="quarantine bad entries")
    a = ap.parse_args(argv)
    _setup_logging()
    from pipeline.store import CorruptEntry, StoreError

    try:
        store = _store(a.store)
        kind = store.kind()
        if kind != "store" and kind != "legacy":
            raise StoreError(store.kind_message(kind))
        if a.repair:
            store.require("verify --repair")
    except StoreError as e:
        return _err(str(e))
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
    for path, reason in store.anomalies():   # e.g. a directory at an object's path
        bad += 1
        print(f"BAD {path.relative_to(store.root)}: {reason}")
        if a.repair:
            store.quarantine_path(path, reason)
    tmp = store.root / "tmp"
    left = list(tmp.iterdir()) if tmp.is_dir() and not tmp.is_symlink() else []
    print(f"checked {n} entries in {store.root}: {bad} bad{' (quarantined)' if a.repair and bad else ''}; "
          f"{len(left)} temp leftover(s)")
    return 1 if bad and not a.repair else 0


def cmd_gc(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="motorlab gc")
    ap.add_argument("--store")
    ap.add_argument("--yes", action="store_true", help="really delete (default: dry run)")
    ap.add_argument("--keep-days", type=float, default=30.0, help="runs newer than this are roots")
    a = ap.parse_args(argv)
    _setup_logging()
    from pipeline.gc import collect
    from pipeline.store import StoreError

    try:
        r = collect(_store(a.store), a.keep_days, a.yes)
    except StoreError as e:
        return _err(f"gc refused, nothing deleted: {e}")
    verb = "removed" if a.yes else "would remove"
    print(f"{verb} {r['entries']} unreachable entr{'y' if r['entries'] == 1 else 'ies'} and {r['objects']} "
          f"object(s), {r['bytes'] / 1e6:.1f} MB; kept {r['kept']} reachable entries"
          + ("" if a.yes else " (dry run; pass --yes)"))
    return 0


def cmd_pin(argv: list[str]) -> int:
    if not argv:
        return _err("pin needs a NAME")
    name, overrides = argv[0], argv[1:]
    _setup_logging()
    from pipeline.safepath import UnsafePath, check_name
    from pipeline.store import StoreError

    try:
        check_name(name, "pin name")
        from pipeline.app import build, compose, to_plain

        graph, engine, targets = build(to_plain(compose(overrides)), overrides)
        keys = [engine.key(n) for n in graph.needed(targets)]
        engine.store.require("pin", create=True)
        engine.store.write_pin(name, keys)
    except (UnsafePath, StoreError) as e:
        return _err(str(e))
    except Exception as e:
        return _err(_friendly(e))
    print(f"pinned {len(keys)} keys as {name}")
    return 0


def cmd_show(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="motorlab show")
    ap.add_argument("what", nargs="?", help="a key (prefix), a table file, or nothing with --sweep")
    ap.add_argument("--sweep", help="sweep id (the sweep directory's name): rebuild its table")
    ap.add_argument("--store")
    a = ap.parse_args(argv)
    import pandas as pd

    from pipeline.safepath import UnsafePath, check_name
    from pipeline.store import CorruptEntry, StoreError

    pd.set_option("display.width", 200)
    pd.set_option("display.max_columns", 50)
    try:
        store = _store(a.store)
    except StoreError as e:
        return _err(str(e))
    if a.sweep:
        from pipeline.app import sweep_records, sweep_table

        try:
            check_name(a.sweep, "--sweep")
        except UnsafePath as e:
            return _err(str(e))
        recs = sweep_records(store, a.sweep)
        if not recs:
            return _err(f"no job records for sweep {a.sweep!r} in {store.root}")
        print(sweep_table(recs).to_string(index=False))
        return 0
    if not a.what:
        return _err("show needs a key, a table file, or --sweep ID")
    p = Path(a.what)
    if p.is_file():
        if p.suffix not in (".parquet", ".csv"):
            return _err(f"{p} is not a table file (expected a .csv or .parquet file, a store key, or --sweep ID)")
        try:
            df = pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p)
        except Exception as e:
            first = (str(e).strip().splitlines() or [""])[0][:200]
            return _err(f"cannot read table {p}: {type(e).__name__}: {first}")
        print(df.to_string(index=False))
        return 0
    if p.exists():
        return _err(f"{p} is not a table file (expected a .csv or .parquet file, a store key, or --sweep ID)")
    matches = [k for k in store.keys() if k.startswith(a.what)]
    if len(matches) != 1:
        return _err(f"{a.what!r} matches {len(matches)} store keys in {store.root} (need exactly one)")
    try:
        v = store.load(matches[0])
    except (CorruptEntry, KeyError) as e:
        return _err(f"cannot show {matches[0][:12]}: {e}")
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
    ap.add_argument("--sign", action="store_true",
                    help="add an HMAC-SHA256 signature with the key in $MOTORLAB_PACK_KEY")
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args(argv)
    from pipeline import canonical
    from pipeline.app import build, compose, to_plain
    from pipeline.pack import export, pack_key
    from pipeline.safepath import output_file

    try:
        dest = output_file(a.to, "export --to")
        key = pack_key("export --sign") if a.sign else None
        plain = to_plain(compose(a.overrides))
        graph, engine, targets = build(plain, a.overrides)
        keys = [engine.key(n) for n in graph.needed(targets)]
        if graph.report:
            keys.append(canonical.digest({"render_of": engine.key(graph.report),
                                          "name": plain.get("name") or "run", "v": 1}))
        missing = [n for n in graph.needed(targets) if engine.store.manifest(engine.key(n)) is None]
        info = export(engine.store, keys, dest, key=key)
    except Exception as e:
        return _err(str(e) if isinstance(e, ValueError) else _friendly(e))
    print(f"exported {info['entries']} entries ({info['files']} files, {info['bytes'] / 1e6:.1f} MB) to {a.to}"
          + (" (signed)" if a.sign else "")
          + (f"; {len(missing)} stage(s) not in the store: {', '.join(missing)}" if missing else ""))
    return 0


def cmd_import(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="motorlab import")
    ap.add_argument("pack")
    ap.add_argument("--store")
    ap.add_argument("--require-signature", action="store_true",
                    help="refuse a pack without a valid HMAC-SHA256 signature ($MOTORLAB_PACK_KEY)")
    ap.add_argument("--max-bytes", type=int, default=None,
                    help="refuse a pack whose members add up to more (default $MOTORLAB_IMPORT_MAX_BYTES or 1 GiB)")
    a = ap.parse_args(argv)
    _setup_logging()
    from pipeline.pack import PackError, import_pack
    from pipeline.store import StoreError

    try:
        info = import_pack(_store(a.store), Path(a.pack), require_signature=a.require_signature,
                           max_bytes=a.max_bytes)
    except (PackError, StoreError, OSError) as e:
        return _err(f"import refused, nothing imported: {e}")
    print(f"imported {info['entries']} entries ({info['added']} new, {info['objects']} objects), "
          f"all digests verified{' and the signature checked' if info.get('signed') else ''}")
    return 0


COMMANDS = {"run": cmd_run, "export": cmd_export, "import": cmd_import, "plan": cmd_plan, "verify": cmd_verify, "gc": cmd_gc,
            "show": cmd_show, "pin": cmd_pin, "key": cmd_key}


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

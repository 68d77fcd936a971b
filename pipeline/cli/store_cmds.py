"""``motorlab verify``, ``gc``, ``show`` and ``import``: handling the store."""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from motorlab.pipeline.cli.common import EXIT_CODES, Verb, _err, _level, _setup_logging, _verbosity, register


# -- verify / gc / show / import (store handling) -----------------------------------------------------
def _store(path: str | None):
    """The store named by --store or MOTORLAB_STORE; StoreError if that path is not a directory."""
    from motorlab.pipeline.core.paths import default_store
    from motorlab.pipeline.store.store import Store, StoreError

    p = Path(path) if path else default_store()
    if os.path.lexists(p) and not p.is_dir():
        raise StoreError(f"store {p} is not a directory (check --store / MOTORLAB_STORE)")
    return Store(p)


def _store_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--store", metavar="PATH", help="the store (default: $MOTORLAB_STORE, else artifacts/)")


def _verify_args(p: argparse.ArgumentParser) -> None:
    _store_arg(p)
    p.add_argument("--repair", action="store_true", help="quarantine bad entries (then exit 0)")
    p.add_argument("--adopt", metavar="DIR", help="mark DIR, a store of an older Motorlab (no marker), as a "
                   "store once, then verify it (gc, --repair, import and runs refuse an unmarked store)")
    _verbosity(p)


def cmd_verify(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.store.store import CorruptEntry, StoreError

    try:
        if a.adopt and a.store and Path(a.store).absolute() != Path(a.adopt).absolute():
            raise StoreError(f"verify --adopt {a.adopt} and --store {a.store} name different stores")
        store = _store(a.adopt or a.store)
        if a.adopt:
            print(f"adopted {store.root} as a Motorlab store" if store.adopt()
                  else f"{store.root} is a Motorlab store already (nothing to adopt)")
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


register(Verb("verify", "check every store entry (re-hash); exit 1 if any is bad", _verify_args, cmd_verify,
              epilog=EXIT_CODES))


def _gc_args(p: argparse.ArgumentParser) -> None:
    _store_arg(p)
    p.add_argument("--yes", action="store_true", help="really delete (default: dry run)")
    p.add_argument("--keep-days", type=float, default=30.0, metavar="N",
                   help="run and sweep records newer than N days are roots (default 30)")
    _verbosity(p)


def cmd_gc(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    import math

    from motorlab.pipeline.store.gc import collect
    from motorlab.pipeline.store.store import StoreError

    if not (math.isfinite(a.keep_days) and a.keep_days >= 0):
        return _err(f"gc: --keep-days must be a finite number of days >= 0, got {a.keep_days}; nothing deleted")
    try:
        r = collect(_store(a.store), a.keep_days, a.yes)
    except StoreError as e:
        return _err(f"gc refused, nothing deleted: {e}")
    verb = "removed" if a.yes else "would remove"
    print(f"{verb} {r['entries']} unreachable entr{'y' if r['entries'] == 1 else 'ies'} and {r['objects']} "
          f"object(s), {r['bytes'] / 1e6:.1f} MB; kept {r['kept']} reachable entries"
          + ("" if a.yes else " (dry run; pass --yes)"))
    return 0


register(Verb("gc", "remove entries unreachable from recent runs and pins (dry run unless --yes)",
              _gc_args, cmd_gc, epilog=EXIT_CODES))


def _show_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("what", nargs="?", metavar="KEY|FILE",
                   help="a store key (or unique prefix) or a table file (.parquet/.csv)")
    p.add_argument("--sweep", metavar="ID", help="sweep id (the sweep directory's name): rebuild its table")
    _store_arg(p)
    _verbosity(p)


def cmd_show(a: argparse.Namespace) -> int:
    import pandas as pd

    from motorlab.pipeline.core.safepath import UnsafePath, check_name
    from motorlab.pipeline.store.store import CorruptEntry, StoreError

    pd.set_option("display.width", 200)
    pd.set_option("display.max_columns", 50)
    try:
        store = _store(a.store)
    except StoreError as e:
        return _err(str(e))
    if a.sweep:
        from motorlab.pipeline.results.records import sweep_records, sweep_table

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
    if p.is_dir():  # run and sweep directories
        from motorlab.pipeline.results.runs import RunsError, show_dir

        try:
            print(show_dir(p, store.root))
        except RunsError as e:
            return _err(str(e))
        return 0
    if p.is_file():
        return _show_table_file(p)
    if p.exists():
        return _err(f"{p} is not a table file (expected a .csv or .parquet file, a store key, or --sweep ID)")
    matches = [k for k in store.keys() if k.startswith(a.what)]
    if len(matches) != 1:
        return _err(f"{a.what!r} matches {len(matches)} store keys in {store.root} (need exactly one)")
    try:
        v = store.load(matches[0])
    except (CorruptEntry, KeyError) as e:
        return _err(f"cannot show {matches[0][:12]}: {e}")
    _print_value(v)
    return 0


def _show_table_file(p: Path) -> int:
    """``show FILE``: print a .csv or .parquet table (one line naming what is wrong otherwise)."""
    import pandas as pd

    if p.suffix not in (".parquet", ".csv"):
        return _err(f"{p} is not a table file (expected a .csv or .parquet file, a store key, or --sweep ID)")
    try:
        df = pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p)
    except Exception as e:
        first = (str(e).strip().splitlines() or [""])[0][:200]
        return _err(f"cannot read table {p}: {type(e).__name__}: {first}")
    print(df.to_string(index=False))
    return 0


def _print_value(v: Any) -> None:
    """``show KEY``: a stored table whole; a dict's tables whole, its arrays by dtype and shape."""
    import pandas as pd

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


register(Verb("show", "print a stored table (KEY or FILE), or rebuild a sweep's table (--sweep ID)",
              _show_args, cmd_show, epilog=EXIT_CODES))


def _import_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("pack", metavar="FILE", help="a pack written by motorlab export")
    _store_arg(p)
    p.add_argument("--require-signature", action="store_true",
                   help="refuse a pack without a valid HMAC-SHA256 signature (key in $MOTORLAB_PACK_KEY)")
    p.add_argument("--max-bytes", type=int, default=None, metavar="N",
                   help="refuse a pack whose members add up to more than N bytes "
                        "(default $MOTORLAB_IMPORT_MAX_BYTES, else 1 GiB)")
    _verbosity(p)


def cmd_import(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.store.pack import PackError, import_pack
    from motorlab.pipeline.store.store import StoreError

    try:
        info = import_pack(_store(a.store), Path(a.pack), require_signature=a.require_signature,
                           max_bytes=a.max_bytes)
    except (PackError, StoreError, OSError) as e:
        return _err(f"import refused, nothing imported: {e}")
    print(f"imported {info['entries']} entries ({info['added']} new, {info['objects']} objects), "
          f"all digests verified{' and the signature checked' if info.get('signed') else ''}")
    return 0


register(Verb("import", "unpack a pack after verifying every digest (all or nothing)", _import_args, cmd_import,
              epilog=EXIT_CODES))

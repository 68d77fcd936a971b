"""``motorlab remote``, ``push`` and ``pull``: a remote store on fsspec."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from motorlab.pipeline.cli.common import (
    EXIT_CODES,
    FAILED,
    OK,
    Verb,
    _err,
    _level,
    _overrides_args,
    _require_overrides,
    _setup_logging,
    _source,
    _verbosity,
    build_jobs,
    expand_jobs,
    fail,
    register,
)
from motorlab.pipeline.cli.plan_cmds import graph_name


# -- remote / push / pull (a remote store on fsspec) -------------------------------------
def _remote_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=["add", "list", "remove", "verify"],
                   help="add NAME URL | list | remove NAME | verify [NAME] (re-hash every entry on the remote)")
    p.add_argument("args", nargs="*", metavar="ARG",
                   help="NAME and URL (s3://bucket/prefix, gs://bucket/prefix, file:///path)")
    p.add_argument("--default", action="store_true", help="with add: make this the default remote")
    _verbosity(p)


def cmd_remote(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.store import remote as rm

    want = {"add": (2, 2), "list": (0, 0), "remove": (1, 1), "verify": (0, 1)}[a.action]
    if not want[0] <= len(a.args) <= want[1]:
        return _err({"add": "remote add needs NAME URL", "list": "remote list takes no arguments",
                     "remove": "remote remove needs NAME", "verify": "remote verify takes at most NAME"}[a.action])
    if a.default and a.action != "add":
        return _err("--default goes with remote add")
    try:
        if a.action == "add":
            path = rm.add_remote(a.args[0], a.args[1], default=a.default)
            print(f"remote {a.args[0]} -> {a.args[1]} (in {path})")
        elif a.action == "remove":
            path = rm.remove_remote(a.args[0])
            print(f"removed remote {a.args[0]} (from {path})")
        elif a.action == "list":
            cfg = rm.read_config()
            for name, url in cfg["remotes"].items():
                print(f"{name}\t{rm.redact(url)}{'  (default)' if name == cfg['default'] else ''}")
        else:
            r = rm.resolve(a.args[0] if a.args else None)
            r.check()
            n, problems = r.verify()
            for line in problems:
                print(f"BAD {line}")
            print(f"checked {n} entries on remote {r.name} ({rm.redact(r.url)}): {len(problems)} bad")
            return FAILED if problems else OK
    except (rm.RemoteError, ValueError) as e:
        return _err(str(e))
    return OK


register(Verb("remote", "remote stores: remote add NAME URL | remote list | remote remove NAME",
              _remote_args, cmd_remote, epilog="examples:\n  motorlab remote add lab s3://lab-bucket/motorlab\n"
              "  motorlab remote add share file:///mnt/share/motorlab --default\n"
              "  motorlab push -r lab experiment=toy\n\n"
              "Credentials are never stored: s3fs/gcsfs read AWS_* / ~/.aws / gcloud as usual\n"
              "(AWS_ENDPOINT_URL points s3:// at an S3-compatible server).\n\n" + EXIT_CODES))


def _transfer_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("-r", "--remote", metavar="NAME",
                   help="the remote (default: the config's remote.name / remote.url, else the default remote)")
    _verbosity(p)
    _overrides_args(p)


def _job_remote(a: argparse.Namespace, verb: str):
    """The remote of a push/pull, resolved — and checked before anything is built or written,
    unless this is a pull into an existing store (then only if something must be fetched: a
    cached pull asks the remote nothing)."""
    from motorlab.pipeline.config.compose import compose, to_plain
    from motorlab.pipeline.core.paths import default_store
    from motorlab.pipeline.store import remote as rm

    jobs, _ = expand_jobs(list(a.overrides), bool(getattr(a, "multirun", False)), _source(a))
    plain = to_plain(compose(jobs[0], _source(a)))
    a.composed = {tuple(jobs[0]): plain}     # build_jobs reuses it
    if a.remote:
        r = rm.resolve(a.remote)
    else:
        block = plain.get("remote") or {}
        from motorlab.pipeline.store.runcache import check_block

        check_block(block)
        r = rm.resolve(block.get("name"), block.get("url"))
    from motorlab.pipeline.store.store import Store

    local = Store(Path(plain["store"]) if plain.get("store") else default_store())
    if verb == "push" or local.kind() not in ("store", "legacy"):
        r.check(create=verb == "push")
    return r


def _entry_keys(a: argparse.Namespace) -> tuple[list[str], list[str], Any]:
    """Every store key a run (or sweep) needs, with its report rendering — what export packs."""
    from motorlab.pipeline.core import canonical

    keys: list[str] = []
    names: dict[str, str] = {}
    engine = None
    for _, (graph, engine, targets) in build_jobs(a):
        for n in graph.needed(targets):
            k = engine.key(n)
            if k not in keys:
                keys.append(k)
                names[k] = n
        if graph.report:
            rk = canonical.digest({"render_of": engine.key(graph.report), "name": graph_name(engine), "v": 1})
            if rk not in keys:
                keys.append(rk)
                names[rk] = f"{graph.report}#render"
    assert engine is not None    # build_jobs gives at least one job
    return keys, [names[k] for k in keys], engine.store


def cmd_push(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.store.remote import RemoteError

    try:
        _require_overrides(a, "push")
        r = _job_remote(a, "push")
        keys, names, store = _entry_keys(a)
        from motorlab.pipeline.store.store import CorruptEntry

        def held(k: str) -> bool:
            try:
                return store.manifest(k) is not None
            except CorruptEntry:
                return True          # push checks it, reports it and does not send it
        local = [k for k in keys if held(k)]
        absent = [n for k, n in zip(keys, names) if k not in local and not n.endswith("#render")]
        res = r.push(store, local)
    except RemoteError as e:
        return _err(str(e))
    except Exception as e:
        return fail(e)
    print(f"pushed {len(res.transferred)} entries ({res.objects} objects, {res.bytes / 1e6:.1f} MB) to remote "
          f"{r.name}; {res.skipped} already there"
          + (f"; {len(res.refused)} bad local entr{'y' if len(res.refused) == 1 else 'ies'} not sent" if res.refused else "")
          + (f"; {len(absent)} stage(s) not in the local store: {', '.join(absent)}" if absent else ""))
    return FAILED if res.refused else OK


def cmd_pull(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.store.remote import RemoteError

    try:
        _require_overrides(a, "pull")
        r = _job_remote(a, "pull")
        keys, names, store = _entry_keys(a)
        res = r.pull(store, keys)
    except RemoteError as e:
        return _err(str(e))
    except Exception as e:
        return fail(e)
    for k, why in res.refused.items():
        print(f"motorlab: refused {k[:12]} from remote {r.name}: {why} (it will be recomputed)", file=sys.stderr)
    print(f"pulled {len(res.transferred)} entries ({res.objects} objects, {res.bytes / 1e6:.1f} MB) from remote "
          f"{r.name}, every digest verified; {res.skipped} already here"
          + (f"; {len(res.missing)} not on the remote" if res.missing else "")
          + (f"; {len(res.refused)} refused" if res.refused else ""))
    return FAILED if res.refused else OK


register(Verb("push", "send the store entries a run or (-m) a sweep needs to a remote (what it lacks)",
              _transfer_args, cmd_push, epilog=EXIT_CODES))
register(Verb("pull", "fetch the store entries a run or (-m) a sweep needs from a remote, digests verified",
              _transfer_args, cmd_pull, epilog=EXIT_CODES))

"""``motorlab plan``, ``key``, ``pin`` and ``export``: what a run would do, and its keys."""
from __future__ import annotations

import argparse
import json
from typing import Any

from motorlab.pipeline.cli.common import (
    EXIT_CODES,
    OK,
    UsageError,
    Verb,
    _err,
    _level,
    _overrides_args,
    _require_overrides,
    _setup_logging,
    _verbosity,
    build_jobs,
    fail,
    register,
)


# -- plan / key / pin / export --------------------------------------------------------------------
def _plan_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true",
                   help='print {"stages": [{"stage", "key", "status", "reason"}, ...]} and nothing else on stdout')
    g = p.add_mutually_exclusive_group()
    g.add_argument("--dot", action="store_true",
                   help="print the stage graph as Graphviz DOT (fan-outs grouped; cached / to run and why)")
    g.add_argument("--mermaid", action="store_true", help="print the stage graph as a Mermaid flowchart")
    p.add_argument("-r", "--remote", metavar="NAME",
                   help="mark stages this remote holds as 'remote' (default: the config's remote when remote.pull)")
    _verbosity(p)
    _overrides_args(p)


def cmd_plan(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    try:
        _require_overrides(a, "plan")
        jobs = build_jobs(a)
        if a.dot or a.mermaid:   # the stage graph of one job
            if len(jobs) > 1:
                raise UsageError(f"--dot/--mermaid draw one job's graph; this sweep has {len(jobs)} jobs "
                                 "(drop -m or sweep a single value)")
            from motorlab.pipeline.results.drawgraph import to_dot, to_mermaid

            graph, engine, targets = jobs[0][1]
            print((to_dot if a.dot else to_mermaid)(graph, engine.plan(targets)))
            return OK
        items: list[dict[str, Any]] = []
        earlier: dict[str, dict[str, Any]] = {}   # key -> item: a stage shared with an earlier job is listed once
        for i, (_, (graph, engine, targets)) in enumerate(jobs):
            mine: dict[str, dict[str, Any]] = {}
            for item in engine.plan(targets):
                if item.key in earlier:
                    if i not in earlier[item.key]["jobs"]:
                        earlier[item.key]["jobs"].append(i)
                    continue
                it = dict(item.as_json(), jobs=[i])
                items.append(it)
                mine.setdefault(item.key, it)
            earlier.update(mine)
        _mark_remote(a, jobs, items)
    except Exception as e:
        return fail(e)
    if not a.multirun:
        for it in items:
            it.pop("jobs")
    if a.json:
        out: dict[str, Any] = {"stages": items}
        if a.multirun:
            out["jobs"] = [{"job": i, "overrides": ov} for i, (ov, _) in enumerate(jobs)]
        print(json.dumps(out, indent=1))
        return OK
    if a.multirun:
        for i, (ov, _) in enumerate(jobs):
            print(f"job {i}: {' '.join(ov)}")
    for it in items:
        jobs_col = f"  jobs {','.join(map(str, it['jobs']))}" if a.multirun else ""
        print(f"{it['status']:6s} {it['stage']:40s} {it['key'][:12]}  {it['reason']}{jobs_col}")
    return OK


def _mark_remote(a: argparse.Namespace, jobs, items: list[dict[str, Any]]) -> None:
    """Stages to run that the remote holds get status "remote" (only when a remote is asked
    for with -r or configured with remote.pull)."""
    remote = None
    if getattr(a, "remote", None):
        from motorlab.pipeline.store.remote import resolve

        remote = resolve(a.remote)
    else:
        cache = getattr(jobs[0][1][1].store, "remote", None) if jobs else None
        remote = cache.remote if cache is not None and cache.pull_on else None
    todo = [it for it in items if it["status"] == "run"]
    if remote is None or not todo:
        return
    remote.check()
    held = remote.has_manifests([it["key"] for it in todo])
    for it in todo:
        if it["key"] in held:
            it["status"], it["reason"] = "remote", f"on remote {remote.name}"


register(Verb("plan", "per stage: cached or will run, and why (-m: every job of a sweep, shared stages once)",
              _plan_args, cmd_plan, epilog=EXIT_CODES))


def _all_keys(a: argparse.Namespace) -> list[str]:
    keys: list[str] = []
    for _, (graph, engine, targets) in build_jobs(a):
        for n in graph.needed(targets):
            k = engine.key(n)
            if k not in keys:
                keys.append(k)
    return keys


def _key_args(p: argparse.ArgumentParser) -> None:
    _verbosity(p)
    _overrides_args(p)


def cmd_key(a: argparse.Namespace) -> int:
    """One digest of all plan keys: a CI cache key."""
    import hashlib

    _setup_logging(_level(a))
    try:
        _require_overrides(a, "key")
        keys = _all_keys(a)
    except Exception as e:
        return fail(e)
    print(hashlib.sha256("\n".join(keys).encode()).hexdigest())
    return OK


register(Verb("key", "one digest of every stage key of a run or (-m) a whole sweep: a CI cache key",
              _key_args, cmd_key, epilog=EXIT_CODES))


def _pin_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", metavar="NAME", help="the pin's name (stored as <store>/pins/NAME)")
    _verbosity(p)
    _overrides_args(p, multirun=False)


def cmd_pin(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.core.safepath import UnsafePath, check_name
    from motorlab.pipeline.store.store import StoreError

    try:
        check_name(a.name, "pin name")
        jobs = build_jobs(a)
        graph, engine, targets = jobs[0][1]
        keys = [engine.key(n) for n in graph.needed(targets)]
        engine.store.require("pin", create=True)
        engine.store.write_pin(a.name, keys)
    except (UnsafePath, StoreError) as e:
        return _err(str(e))
    except Exception as e:
        return fail(e)
    print(f"pinned {len(keys)} keys as {a.name}")
    return OK


register(Verb("pin", "pin the keys of a run (GC roots: kept by gc)", _pin_args, cmd_pin, epilog=EXIT_CODES))


def _export_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--to", required=True, metavar="FILE", help="pack file to write (.tar.gz)")
    p.add_argument("--sign", action="store_true",
                   help="add an HMAC-SHA256 signature with the key in $MOTORLAB_PACK_KEY")
    _verbosity(p)
    _overrides_args(p)


def cmd_export(a: argparse.Namespace) -> int:
    from motorlab.pipeline.cli.app import to_plain  # noqa: F401
    from motorlab.pipeline.core import canonical
    from motorlab.pipeline.core.safepath import output_file
    from motorlab.pipeline.store.pack import export, pack_key

    _setup_logging(_level(a))
    try:
        _require_overrides(a, "export")
        dest = output_file(a.to, "export --to")
        key = pack_key("export --sign") if a.sign else None
        keys: list[str] = []
        missing: list[str] = []
        for _, (graph, engine, targets) in build_jobs(a):
            for n in graph.needed(targets):
                k = engine.key(n)
                if k not in keys:
                    keys.append(k)
                    if engine.store.manifest(k) is None:
                        missing.append(n)
            if graph.report:
                rk = canonical.digest({"render_of": engine.key(graph.report),
                                       "name": graph_name(engine), "v": 1})
                if rk not in keys:
                    keys.append(rk)
        info = export(engine.store, keys, dest, key=key)
    except Exception as e:
        return fail(e)
    print(f"exported {info['entries']} entries ({info['files']} files, {info['bytes'] / 1e6:.1f} MB) to {a.to}"
          + (" (signed)" if a.sign else "")
          + (f"; {len(missing)} stage(s) not in the store: {', '.join(missing)}" if missing else ""))
    return OK


def graph_name(engine) -> str:
    """The experiment name a report rendering is keyed by (the engine's scope)."""
    return engine.scope or "run"


register(Verb("export", "pack the store entries a run or (-m) a whole sweep needs (for CI caches)",
              _export_args, cmd_export, epilog=EXIT_CODES))

"""Garbage collection of a store: mark from roots, sweep the rest (RELIABILITY.md promise 9).

Roots: run and sweep records newer than ``keep_days``, every pin, live leases, and manifests
used or committed within the last hour (what a running sweep touches). Everything their
manifests reference (inputs, chunks, outputs) is reachable.

Safety rules (pipeline.safepath): GC refuses a directory that is not a store (no marker and not
an older store's layout); it deletes only manifests at ``manifests/ab/<key>.json`` and regular
files at ``objects/ab/<sha256>`` whose names are valid digests, never through a symlink; a pin
file it cannot read stops it (it must not guess what a broken pin protected).
"""
from __future__ import annotations

import time
from typing import Any

from motorlab.pipeline.store import walk
from motorlab.pipeline.store.store import HEX64, Store

RECENT_S = 3600.0   # manifests and objects used within this window are kept


def reachable(store: Store, keep_days: float) -> set[str]:
    """Keys reachable from the roots (see the module docstring). Raises StoreError on a bad pin."""
    roots: set[str] = set()
    now = time.time()
    for sub in ("runs", "sweeps"):
        for _path, mtime, rec in store.records(sub):
            if now - mtime > keep_days * 86400:
                continue
            keys = rec.get("keys")
            if isinstance(keys, dict):
                roots.update(k for k in keys.values() if isinstance(k, str) and HEX64.match(k))
    for keys in store.pins().values():
        roots.update(keys)
    locks = store.root / "locks"
    for f in locks.glob("*.lease") if locks.is_dir() and not locks.is_symlink() else []:
        k = f.name.split(".")[0]
        if HEX64.match(k):
            roots.add(k)
    for key in store.keys():
        t = store.manifest_mtime(key)
        if t is not None and now - t < RECENT_S:
            roots.add(key)
    def manifest_of(k: str):
        try:
            return store.manifest(k)
        except Exception:           # unreadable: nothing more is reachable through it
            return None

    return set(walk.walk(roots, manifest_of, inputs=True))


def collect(store: Store, keep_days: float, yes: bool) -> dict[str, Any]:
    """Find (``yes``: delete) unreachable entries and unreferenced old objects.

    Returns ``{"entries": n, "objects": n, "bytes": n, "kept": n, "removed": bool}``. Raises
    StoreError for a directory that is not a store, or a pin that cannot be read."""
    store.require("gc")
    live = reachable(store, keep_days)
    dead = [k for k in store.keys() if k not in live]
    referenced: set[str] = set()
    for k in live:
        try:
            m = store.manifest(k)
        except Exception:
            m = None
        for o in (m or {}).get("outputs", []):
            referenced.add(o["digest"])
    now = time.time()
    objs = [(p, st) for p, st in store.objects()
            if p.name not in referenced and now - st.st_mtime > RECENT_S]
    size = sum(st.st_size for _p, st in objs)
    if yes:
        for k in dead:
            t = store.manifest_mtime(k)   # something may have used it since marking: recent stays
            if t is None or time.time() - t < RECENT_S:
                continue
            store.remove(k)
        for p, _st in objs:
            try:
                if time.time() - p.lstat().st_mtime < RECENT_S:
                    continue
            except OSError:
                continue
            store.remove_object(p)
    return {"entries": len(dead), "objects": len(objs), "bytes": size, "kept": len(live), "removed": yes}

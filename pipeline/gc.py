"""Garbage collection: what the store must keep (the reachability walk) and what it may drop.

``reachable`` walks from the roots — recent run and sweep records, pins, live leases, and
manifests committed within the last hour — through every manifest's inputs and chunks.
``collect`` lists the unreachable entries and unreferenced objects; deleting them is the caller's.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

from pipeline.store import Store

#: Entries and objects touched this recently are never collected (a running job may use them).
RECENT_S = 3600


def _manifest_mtime(store: Store, key: str) -> float:
    # Store has no public accessor for a manifest's mtime (see the issue-13 report)
    return store._man(key).stat().st_mtime


def reachable(store: Store, keep_days: float) -> set[str]:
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
            if now - _manifest_mtime(store, key) < RECENT_S:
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


def collect(store: Store, live: set[str]) -> tuple[list[str], list[Path]]:
    """Entries not in ``live`` and object files no live manifest references (older than an hour)."""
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
        if f.is_file() and f.name not in referenced and now - f.stat().st_mtime > RECENT_S:
            objs.append(f)
    return dead, objs

"""The one walk of the manifest graph: which entries an entry references.

An entry's manifest references its chunk entries (``chunks``) and, through its inputs, the
entries it was computed from (``components.inputs``). Garbage collection follows both (an input
of something kept is kept); packs follow chunks only (a pack carries entries, not their history).
"""
from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from motorlab.pipeline.store.layout import HEX64


def references(manifest: dict[str, Any], *, inputs: bool = True) -> list[str]:
    """The keys ``manifest`` references: its chunks, and its inputs' keys when ``inputs``."""
    out: list[str] = []
    if inputs:
        for v in ((manifest.get("components") or {}).get("inputs") or {}).values():
            out.extend(x for x in (v if isinstance(v, list) else [v]) if isinstance(x, str) and HEX64.match(x))
    out.extend(x for x in manifest.get("chunks") or [] if isinstance(x, str) and HEX64.match(x))
    return out


def walk(roots: Iterable[str], manifest_of: Callable[[str], dict[str, Any] | None], *,
         inputs: bool = True) -> dict[str, dict[str, Any] | None]:
    """Every key reachable from ``roots`` mapped to its manifest (``None``: no manifest)."""
    seen: dict[str, dict[str, Any] | None] = {}
    todo = list(roots)
    while todo:
        k = todo.pop()
        if k in seen:
            continue
        m = seen[k] = manifest_of(k)
        if m:
            todo.extend(references(m, inputs=inputs))
    return seen

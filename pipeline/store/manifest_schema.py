"""The one manifest schema, checked wherever a manifest enters: the store's own reads, import
(packs) and pull (remotes): an entry from anywhere is held to the same rules.

Every field Motorlab later reads is checked for type, range and (for keys and digests) form, so
an entry that passes cannot make ``gc``, ``export``, ``push`` or a run fail later:

* ``schema`` (the constant), ``key`` (its own key), ``kind`` (dict / dataframe / ndarray);
* ``outputs``: 1..MAX_OUTPUTS objects ``{name: identifier, format: known, digest: sha256,
  size: int in [0, MAX_OBJECT]}``, names unique;
* ``stage`` / ``index_as`` / ``host``: strings of at most 512 characters, no NUL or newline;
* ``chunks``: a list (at most MAX_CHUNKS) of store keys;
* ``components``: an object; its ``inputs`` an object of identifier → key or list of keys;
* ``created``: a finite number; ``timings`` / ``libs``: objects.

:func:`parse` also bounds the bytes (``MAX_MANIFEST``) and the nesting (``core.bounded``).
A violation raises :class:`CorruptEntry` naming the key, the stage and the field.
"""
from __future__ import annotations

import math
from typing import Any, TypeGuard

from motorlab.pipeline.core import bounded
from motorlab.pipeline.store.layout import FORMATS, HEX64, KINDS, MAX_MANIFEST, NAME, SCHEMA, CorruptEntry

MAX_OUTPUTS = 10_000
MAX_CHUNKS = 100_000
MAX_OBJECT = 1 << 46          # 64 TiB: any larger size is a lie
MAX_TEXT = 512


def _is_int(v: Any) -> TypeGuard[int]:
    return isinstance(v, int) and not isinstance(v, bool)


def _text_ok(v: Any) -> bool:
    return isinstance(v, str) and 0 < len(v) <= MAX_TEXT and not any(c in v for c in "\0\n\r")


def _keys_ok(v: Any, limit: int) -> bool:
    return isinstance(v, list) and len(v) <= limit and all(isinstance(x, str) and HEX64.match(x) for x in v)


def problem(key: str, m: Any) -> str | None:
    """What is wrong with manifest ``m`` of ``key`` (one phrase), or None if it is well formed."""
    if not isinstance(m, dict) or m.get("schema") != SCHEMA:
        return "has the wrong schema"
    if m.get("key") != key:
        return f"names key {str(m.get('key'))[:12]!r}, not its own"
    if m.get("kind") not in KINDS:
        return f"has unknown kind {str(m.get('kind'))[:40]!r} (allowed: {', '.join(sorted(KINDS))})"
    why = _outputs_problem(m.get("outputs"))
    if why:
        return why
    for f in ("stage", "index_as", "host"):
        if f in m and not _text_ok(m[f]):
            return f"has a bad {f!r} (a string of 1..{MAX_TEXT} characters, no NUL or newline)"
    if "chunks" in m and not _keys_ok(m["chunks"], MAX_CHUNKS):
        return f"has a bad 'chunks' (a list of at most {MAX_CHUNKS} store keys)"
    if "components" in m:
        why = _components_problem(m["components"])
        if why:
            return why
    if "created" in m and not (isinstance(m["created"], (int, float)) and not isinstance(m["created"], bool)
                               and math.isfinite(m["created"])):
        return "has a bad 'created' (a finite number)"
    for f in ("timings", "libs"):
        if f in m and not isinstance(m[f], dict):
            return f"has a bad {f!r} (an object)"
    return None


def _outputs_problem(outs: Any) -> str | None:
    if not isinstance(outs, list) or not outs:
        return "lists no outputs"
    if len(outs) > MAX_OUTPUTS:
        return f"lists {len(outs)} outputs (limit {MAX_OUTPUTS})"
    names: set[str] = set()
    for o in outs:
        if not isinstance(o, dict):
            return "has a malformed output"
        name, dig, fmt, size = o.get("name"), o.get("digest"), o.get("format"), o.get("size")
        if not isinstance(name, str) or not NAME.match(name) or len(name) > MAX_TEXT:
            return f"has an unsafe output name {str(name)[:40]!r}"
        if name in names:
            return f"lists output {name!r} twice"
        names.add(name)
        if not isinstance(dig, str) or not HEX64.match(dig):
            return f"has an output digest that is not sha256 hex: {str(dig)[:70]!r}"
        if fmt not in FORMATS:
            return f"has unknown format {str(fmt)[:40]!r}"
        if not _is_int(size) or not 0 <= size <= MAX_OBJECT:
            return f"has a bad size for output {name!r} (an integer in 0..{MAX_OBJECT})"
    return None


def _components_problem(c: Any) -> str | None:
    if not isinstance(c, dict):
        return "has a bad 'components' (an object)"
    ins = c.get("inputs")
    if ins is None:
        return None
    if not isinstance(ins, dict):
        return "has a bad 'components.inputs' (an object of input name -> store key(s))"
    for kw, v in ins.items():
        if not NAME.match(kw) or not (isinstance(v, str) and HEX64.match(v) or _keys_ok(v, MAX_CHUNKS)):
            return f"has a bad 'components.inputs' entry {kw[:40]!r} (a store key or a list of them)"
    return None


def check(key: str, m: Any) -> None:
    """Raise CorruptEntry unless ``m`` is a well-formed manifest for ``key``."""
    why = problem(key, m)
    if why:
        stage = str(m["stage"]) if isinstance(m, dict) and _text_ok(m.get("stage")) else "?"
        raise CorruptEntry(key, f"manifest {why}", stage)


def parse(key: str, raw: bytes | bytearray, what: str = "manifest") -> dict[str, Any]:
    """The checked manifest of ``key`` from its bytes (size, depth, JSON, schema)."""
    try:
        m = bounded.loads_json(raw, what, MAX_MANIFEST)
    except (ValueError, UnicodeDecodeError) as e:
        raise CorruptEntry(key, f"{what} is not valid JSON ({str(e)[:200]})") from None
    check(key, m)
    return m

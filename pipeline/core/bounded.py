"""JSON and TOML that Motorlab parses, with size and nesting limits.

Python's parsers recurse per nesting level: a 100k-deep ``[[[[…`` ends in ``RecursionError``
(or, for tomllib, a long stall first). Every JSON/TOML document Motorlab reads from a store, a
remote, a pack or a project goes through :func:`loads_json` / :func:`loads_toml`, which refuse
a document deeper than :data:`MAX_DEPTH` before it is parsed, and one larger than the caller's
byte limit, with :class:`TooDeep` / :class:`TooBig` (both ``ValueError``: callers that already
handle "not valid JSON" handle these too).
"""
from __future__ import annotations

import json
import re
from typing import Any

#: nesting a Motorlab document may have (manifests use 4 levels; configs a handful)
MAX_DEPTH = 64
_OPEN = {ord("["), ord("{")}
_TOKENS = re.compile(rb'"(?:[^"\\]|\\.)*"|[\[\]{}]', re.S)
_TOML_TOKENS = re.compile(rb'"""(?:[^\\]|\\.)*?"""|\'\'\'.*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*|[\[\]{}]',
                          re.S)


class TooDeep(ValueError):
    """A document nests deeper than :data:`MAX_DEPTH`."""


class TooBig(ValueError):
    """A document is larger than the limit for what it is."""


def depth(raw: bytes, toml: bool = False, limit: int = MAX_DEPTH) -> int:
    """The deepest bracket nesting of a JSON (or TOML) document, strings and comments skipped;
    stops counting (returns early) once it passes :data:`MAX_DEPTH`."""
    d = best = 0
    for m in (_TOML_TOKENS if toml else _TOKENS).finditer(raw):
        c = m.group()
        if len(c) != 1:
            continue
        if c[0] in _OPEN:
            d += 1
            if d > best:
                best = d
                if best > limit:
                    return best
        else:
            d -= 1
    return best


def _raw(data: bytes | bytearray | str) -> bytes:
    return data.encode("utf-8", "surrogatepass") if isinstance(data, str) else bytes(data)


def _check(raw: bytes, what: str, limit: int | None, toml: bool, max_depth: int = MAX_DEPTH) -> None:
    if limit is not None and len(raw) > limit:
        raise TooBig(f"{what} has {len(raw)} bytes (limit {limit})")
    if depth(raw, toml, max_depth) > max_depth:
        raise TooDeep(f"{what} nests deeper than {max_depth} levels")


def loads_json(data: bytes | bytearray | str, what: str = "JSON document", limit: int | None = None,
               max_depth: int = MAX_DEPTH) -> Any:
    """``json.loads`` with a size limit and :data:`MAX_DEPTH`; ValueError (TooDeep, TooBig,
    JSONDecodeError) or UnicodeDecodeError on a bad document."""
    raw = _raw(data)
    _check(raw, what, limit, toml=False, max_depth=max_depth)
    try:
        return json.loads(raw)
    except RecursionError:   # cannot happen below MAX_DEPTH; kept as a last line of defence
        raise TooDeep(f"{what} nests too deeply") from None


def loads_toml(data: bytes | bytearray | str, what: str = "TOML document", limit: int | None = None) -> dict:
    """``tomllib.loads`` with a size limit and :data:`MAX_DEPTH` (dotted keys count as one
    level each only in the parsed value; brackets are what is bounded before parsing)."""
    import tomllib

    raw = _raw(data)
    _check(raw, what, limit, toml=True)
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except RecursionError:
        raise TooDeep(f"{what} nests too deeply") from None

"""Canonical JSON for cache keys: sorted keys, normalised numbers, portable paths."""
from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any

from motorlab.pipeline.core.paths import project_root


class KeyError_(ValueError):
    """A value that cannot be part of a cache key (NaN, an unsupported type)."""


def _norm(value: Any, where: str) -> Any:
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise KeyError_(f"{where}: non-finite number {value!r} cannot be part of a config")
        if value.is_integer() and abs(value) < 2**53:
            return int(value)
        return value
    if isinstance(value, str):
        return _norm_path(value)
    if isinstance(value, dict):
        return {str(k): _norm(v, f"{where}.{k}") for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_norm(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return _norm(value.tolist(), where)
    raise KeyError_(f"{where}: value of type {type(value).__name__} cannot be part of a cache key")


def _norm_path(s: str) -> str:
    """Absolute paths inside the project become relative; other absolute paths to existing files
    are replaced by their content digest, so keys do not depend on where a checkout lives."""
    if not s or not os.path.isabs(s):
        return s
    p = Path(s)
    try:
        return p.resolve().relative_to(project_root()).as_posix()
    except ValueError:
        pass
    if p.is_file():
        return "file-sha256:" + model_digest(p)
    return s


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


XML_SUFFIXES = (".xml", ".mjcf", ".urdf")


def _looks_like_xml(path: Path) -> bool:
    """An MJCF named ``arm.model`` is XML too: the file starts with ``<`` (after a BOM/space)."""
    try:
        with open(path, "rb") as f:
            head = f.read(64)
    except OSError:
        return False
    return head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"<")


def model_digest(path: Path) -> str:
    """A model file's digest for keys: an XML model (MJCF, URDF) in canonical form —
    C14N 2.0 without comments, whitespace-only text dropped, so comments, indentation and
    attribute order do not count while every element, attribute value and text does (also an XML
    file by content, whatever its suffix); any other file (or XML that does not parse) byte for
    byte."""
    if Path(path).suffix.lower() in XML_SUFFIXES or _looks_like_xml(path):
        import xml.etree.ElementTree as ET

        try:
            text = ET.canonicalize(from_file=str(path), with_comments=False, strip_text=True)
        except (ET.ParseError, ValueError, UnicodeDecodeError):
            return file_digest(path)
        return "c14n:" + hashlib.sha256(text.encode("utf-8")).hexdigest()
    return file_digest(path)


def canonical(value: Any, where: str = "config") -> Any:
    return _norm(value, where)


def dumps(value: Any) -> str:
    return json.dumps(canonical(value), sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def digest(value: Any) -> str:
    return hashlib.sha256(dumps(value).encode()).hexdigest()

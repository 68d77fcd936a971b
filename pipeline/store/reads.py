"""Reading entries: manifests (schema-checked), objects (digest-checked on first use, stamped),
quarantine of what is found bad."""
from __future__ import annotations

import hashlib
import logging
import os
import re
import stat
import time
import uuid
from pathlib import Path
from typing import Any

from motorlab.pipeline.core import bounded
from motorlab.pipeline.store import manifest_schema
from motorlab.pipeline.store.base import _StoreBase
from motorlab.pipeline.store.layout import (
    MAX_MANIFEST,
    CorruptEntry,
    _fsync_dir,
    _NotRegular,
    _read_nofollow,
    _write_file,
)
from motorlab.pipeline.store.serialize import FormatError, check_magic, decode

log = logging.getLogger("motorlab.store")


class _Reads(_StoreBase):
    """Reading entries: manifests (schema-checked), objects (digest-checked on first use, stamped),"""

    def manifest(self, key: str) -> dict[str, Any] | None:
        """The manifest of ``key`` after schema checks, or None if absent. Raises CorruptEntry."""
        path = self._man(key)
        try:
            self._safe(path, key)
            st = os.lstat(path)
        except FileNotFoundError:
            return None
        if not stat.S_ISREG(st.st_mode):
            raise CorruptEntry(key, "manifest is not a regular file")
        if st.st_size > MAX_MANIFEST:
            raise CorruptEntry(key, f"manifest has {st.st_size} bytes (limit {MAX_MANIFEST})")
        try:
            raw = _read_nofollow(path, MAX_MANIFEST + 1)[0]
        except FileNotFoundError:
            return None
        except _NotRegular:
            raise CorruptEntry(key, "manifest is not a regular file") from None
        try:
            m = bounded.loads_json(raw, "manifest", MAX_MANIFEST)
        except (ValueError, UnicodeDecodeError) as e:
            raise CorruptEntry(key, f"manifest is not valid JSON ({str(e)[:200]})",
                               self._guess_stage(key, raw)) from None
        if isinstance(m, dict) and not isinstance(m.get("stage"), str):
            m = dict(m, stage=self._guess_stage(key, b""))
        self._check_manifest(key, m)
        return m

    def _guess_stage(self, key: str, raw: bytes) -> str:
        """The stage of an entry whose manifest is unreadable: from its bytes, else the index."""
        hit = re.search(rb'"stage":\s*"([^"\\]{1,200})"', raw)
        if hit:
            return hit.group(1).decode("utf-8", "replace")
        d = self.root / "index"
        try:
            if stat.S_ISDIR(os.lstat(d).st_mode):
                for f in d.glob("*.json"):
                    try:
                        rec = bounded.loads_json(_read_nofollow(f, MAX_MANIFEST)[0])
                    except (OSError, ValueError):
                        continue
                    if isinstance(rec, dict) and rec.get("key") == key and isinstance(rec.get("stage"), str):
                        return rec["stage"]
        except OSError:
            pass
        return "?"

    def _touch(self, path: Path, min_age: float = 600.0) -> None:
        """Refresh the mtime of a used manifest/object so GC's recency rule keeps it."""
        if not self.writable:
            return
        try:
            if time.time() - os.lstat(path).st_mtime > min_age:
                os.utime(path, follow_symlinks=False)
        except OSError:
            pass

    @staticmethod
    def check_manifest(key: str, m: Any) -> None:
        """Raise CorruptEntry unless ``m`` is a well-formed manifest for ``key``."""
        _Reads._check_manifest(key, m)

    @staticmethod
    def _check_manifest(key: str, m: Any) -> None:
        manifest_schema.check(key, m)

    def _read_object(self, key: str, stage: str, o: dict[str, Any], *, full: bool) -> bytes:
        path = self._safe(self._obj(o["digest"]), key, stage)
        try:
            st = os.lstat(path)
        except FileNotFoundError:
            raise CorruptEntry(key, f"object {o['digest'][:12]} ({o['name']}) is missing", stage) from None
        if not stat.S_ISREG(st.st_mode):
            raise CorruptEntry(key, f"object {o['digest'][:12]} is not a regular file", stage)
        if st.st_size != o["size"]:
            raise CorruptEntry(key, f"object {o['name']} has {st.st_size} bytes, manifest says {o['size']}", stage)
        try:  # O_NOFOLLOW + fstat: the file checked is the file read (no swap for a symlink/FIFO)
            data, st = _read_nofollow(path, o["size"] + 1, mutable=o["format"] == "npy")
        except FileNotFoundError:
            raise CorruptEntry(key, f"object {o['digest'][:12]} ({o['name']}) vanished", stage) from None
        except _NotRegular:
            raise CorruptEntry(key, f"object {o['digest'][:12]} is not a regular file", stage) from None
        if len(data) != o["size"]:
            raise CorruptEntry(key, f"object {o['name']} was truncated while reading", stage)
        if not check_magic(o["format"], data[:64]):
            raise CorruptEntry(key, f"object {o['name']} is not {o['format']} (bad magic)", stage)
        if full or not self._stamped(o["digest"], st):
            if hashlib.sha256(data).hexdigest() != o["digest"]:
                raise CorruptEntry(key, f"object {o['name']} does not match its digest", stage)
            self._stamp(o["digest"], st)
        return data

    def _stamp_path(self, digest: str) -> Path:
        return self.root / "verified" / digest

    def _stamped(self, digest: str, st: os.stat_result) -> bool:
        if digest in self._verified_here:
            return True
        try:
            p = self._safe(self._stamp_path(digest))
            return _read_nofollow(p, 256)[0].decode() == f"{st.st_size} {st.st_mtime_ns} {st.st_ino}"
        except (OSError, UnicodeDecodeError, CorruptEntry, _NotRegular):
            return False

    def _stamp(self, digest: str, st: os.stat_result) -> None:
        self._verified_here.add(digest)
        if not self.writable:
            return
        try:
            self._atomic_write(self._stamp_path(digest), f"{st.st_size} {st.st_mtime_ns} {st.st_ino}".encode())
        except (OSError, CorruptEntry):
            pass

    def load(self, key: str, *, full_verify: bool = False) -> Any:
        """Load the value stored under ``key``. Raises KeyError if absent, CorruptEntry if bad."""
        m = self.manifest(key)
        if m is None:
            raise KeyError(key)
        parts = [(o["name"], o["format"], self._read_object(key, m.get("stage", "?"), o, full=full_verify))
                 for o in m["outputs"]]
        try:
            value = decode(m["kind"], parts)
        except FormatError as e:
            raise CorruptEntry(key, str(e), m.get("stage", "?")) from None
        self._touch(self._man(key))
        return value

    def check(self, key: str, *, full: bool = True) -> None:
        """Raise CorruptEntry unless ``key``'s manifest and objects are intact (and decodable)."""
        self.load(key, full_verify=full)

    def has(self, key: str) -> bool:
        """True if ``key`` has a valid manifest whose objects exist with the right sizes."""
        m = self.manifest(key)
        if m is None:
            return False
        stage = m.get("stage", "?")
        for o in m["outputs"]:
            try:
                st = os.lstat(self._safe(self._obj(o["digest"]), key, stage))
            except FileNotFoundError:
                raise CorruptEntry(key, f"object {o['digest'][:12]} ({o['name']}) is missing", stage) from None
            if not stat.S_ISREG(st.st_mode) or st.st_size != o["size"]:
                raise CorruptEntry(key, f"object {o['name']} has the wrong size or type", stage)
        self._touch(self._man(key))  # in use: GC's recency rule keeps it while jobs run
        return True

    def quarantine(self, key: str, reason: str) -> Path | None:
        """Move a bad manifest aside (its objects stay; GC removes unreferenced ones).

        Never follows a symlink: if a component of the manifest's path is a symlink (planted
        ``manifests/ab -> /elsewhere``), that symlink itself is moved aside, not its target.
        """
        src = self._man(key)
        if not self.writable:
            return None
        link = self._first_link(src)
        if link is not None and link != src:
            src = link            # move the symlinked directory entry, never what it points at
        dst_dir = self.root / "quarantine" / f"{key}.{int(time.time())}.{uuid.uuid4().hex[:6]}"
        try:
            self._mkdirs(dst_dir)
            _write_file(dst_dir / "reason.txt", (reason + "\n").encode())
            os.replace(src, dst_dir / ("manifest.json" if src.name.endswith(".json") else src.name))
            _fsync_dir(src.parent)
        except FileNotFoundError:
            pass
        except (OSError, CorruptEntry) as e:
            log.error("could not quarantine %s: %s", key[:12], e)
            return None
        log.warning("quarantined store entry %s: %s", key[:12], reason)
        return dst_dir

"""GC roots and the exchange API packs and remotes use: pins, run / sweep records, staging and
linking entries that come from elsewhere."""
from __future__ import annotations

import errno
import json
import logging
import os
import stat
from pathlib import Path
from typing import Any, Iterable

from motorlab.pipeline.core import bounded, safepath
from motorlab.pipeline.store.commits import _Commits
from motorlab.pipeline.store.layout import (
    HEX64,
    MAX_MANIFEST,
    MAX_RECORD,
    CorruptEntry,
    StoreError,
    _fsync_dir,
    _NotRegular,
    _read_nofollow,
)

log = logging.getLogger("motorlab.store")


class _Exchange(_Commits):
    """GC roots and the exchange API packs and remotes use: pins, run / sweep records, staging and"""

    def write_pin(self, name: str, keys: list[str]) -> Path:
        """Write ``pins/<name>`` (a plain name, see safepath) atomically, never through a symlink."""
        safepath.check_name(name, "pin name")
        bad = [k for k in keys if not HEX64.match(k)]
        if bad:
            raise StoreError(f"pin {name}: {bad[0]!r} is not a store key")
        if not self.writable:
            raise StoreError(f"pin {name}: {self.why_not_writable}; nothing was pinned")
        path = self.root / "pins" / name
        try:
            safepath.no_links(self.root, path, "pin")
            self._atomic_write(path, ("\n".join(keys) + "\n").encode())
        except safepath.UnsafePath as e:
            raise StoreError(str(e)) from None
        except CorruptEntry as e:
            raise StoreError(f"pin {name}: {e.reason}") from None
        except OSError as e:
            raise StoreError(f"pin {name}: cannot write {path}: {e.strerror or e}") from None
        return path

    def pins(self) -> dict[str, list[str]]:
        """{pin name: keys}. Raises StoreError naming the file for anything that is not a pin
        (not UTF-8, not keys, a symlink): GC must not guess what a broken pin protected. Pins
        in subdirectories (written by older versions, ``pin a/b``) are read too."""
        out: dict[str, list[str]] = {}
        d = self.root / "pins"
        try:
            st = os.lstat(d)
        except FileNotFoundError:
            return out
        if not stat.S_ISDIR(st.st_mode):
            raise StoreError(f"{d} is not a directory (a symlink?); fix or remove it")
        for dirpath, dirnames, filenames in os.walk(d, followlinks=False):
            for n in sorted(dirnames + filenames):
                p = Path(dirpath) / n
                rel = p.relative_to(self.root)
                if os.path.islink(p):
                    raise StoreError(f"{rel} in {self.root} is a symlink, not a pin; remove it")
                if n in dirnames:
                    continue
                try:
                    raw = _read_nofollow(p, MAX_RECORD + 1)[0]
                    if len(raw) > MAX_RECORD:
                        raise StoreError(f"{rel} in {self.root} is over {MAX_RECORD} bytes: not a pin; remove it")
                    text = raw.decode("utf-8")
                except UnicodeDecodeError:
                    raise StoreError(f"{rel} in {self.root} is not a pin (not UTF-8 text); fix or remove it") from None
                except _NotRegular:
                    raise StoreError(f"{rel} in {self.root} is not a regular file; remove it") from None
                except OSError as e:
                    raise StoreError(f"cannot read {rel} in {self.root}: {e.strerror or e}") from None
                keys = text.split()
                bad = [k for k in keys if not HEX64.match(k)]
                if bad:
                    raise StoreError(f"{rel} in {self.root} is not a pin ({bad[0][:40]!r} is not a store key)")
                out[str(p.relative_to(d))] = keys
        return out

    def records(self, sub: str) -> Iterable[tuple[Path, float, dict[str, Any]]]:
        """(path, mtime, record) of the JSON records under ``runs/`` or ``sweeps/`` (symlinks
        not followed; unreadable records skipped with a warning)."""
        d = self.root / sub
        try:
            if not stat.S_ISDIR(os.lstat(d).st_mode):
                return
        except FileNotFoundError:
            return
        for dirpath, dirnames, filenames in os.walk(d, followlinks=False):
            for n in sorted(filenames):
                if not n.endswith(".json"):
                    continue
                p = Path(dirpath) / n
                try:
                    raw, st = _read_nofollow(p, MAX_RECORD)
                    rec = bounded.loads_json(raw)
                except (OSError, ValueError) as e:
                    log.warning("skipping unreadable record %s: %s", p.relative_to(self.root), e)
                    continue
                if isinstance(rec, dict):
                    yield p, st.st_mtime, rec

    def stage_dir(self, label: str) -> Path:
        """A fresh directory in tmp/ (cleaned by clean_tmp once its writer is dead)."""
        d = self._tmp_name(label)
        d.mkdir()
        return d

    def place_object(self, digest: str, staged: Path) -> None:
        """Move a staged, fsynced file to its object address (see ``commit``)."""
        self._place_object(digest, staged)

    def link_manifest(self, key: str, staged: Path) -> bool:
        """Commit a staged manifest under ``key``: True if added, False if one is there already."""
        final = self._man(key)
        self._mkdirs(final.parent)
        self._safe(final, key)
        try:
            os.link(staged, final)
        except FileExistsError:
            return False
        except OSError as e:
            if e.errno in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
                if os.path.lexists(final):
                    return False
                os.replace(staged, final)
            else:
                raise
        _fsync_dir(final.parent)
        return True

    def read_manifest_bytes(self, key: str) -> bytes:
        """The bytes of ``key``'s manifest (checked as ``manifest`` checks it)."""
        if self.manifest(key) is None:
            raise KeyError(key)
        return _read_nofollow(self._safe(self._man(key), key), MAX_MANIFEST)[0]

    def open_object(self, digest: str):
        """A binary file object of the object ``digest`` (regular file, no symlink followed)."""
        path = self._safe(self._obj(digest))
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0))
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise CorruptEntry("?" * 64, f"object {digest[:12]} is not a regular file")
        return os.fdopen(fd, "rb")

    def has_object(self, digest: str, size: int | None = None) -> bool:
        try:
            st = os.lstat(self._safe(self._obj(digest)))
        except (OSError, CorruptEntry):
            return False
        return stat.S_ISREG(st.st_mode) and (size is None or st.st_size == size)

    def write_record(self, relpath: str, record: dict[str, Any]) -> Path | None:
        """Write a small JSON record (run or sweep job) atomically; never raises."""
        if not self.writable:
            return None
        p = self.root / relpath
        try:
            data = json.dumps(record, sort_keys=True, indent=1, default=str).encode()
            self._atomic_write(p, data)
            if self.remote is not None:    # a sweep's job records reach the remote (one table)
                self.remote.send_record(relpath, data)
            return p
        except (OSError, CorruptEntry) as e:
            log.warning("could not write record %s: %s", relpath, e)
            return None

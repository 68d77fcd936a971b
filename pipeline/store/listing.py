"""Walking a store: its keys, objects and links, what is anomalous, removal (for gc and verify)."""
from __future__ import annotations

import logging
import os
import stat
import time
import uuid
from pathlib import Path
from typing import Iterable

from motorlab.pipeline.core import safepath
from motorlab.pipeline.store.base import _StoreBase
from motorlab.pipeline.store.layout import HEX64, CorruptEntry, _fsync_dir, _write_file

log = logging.getLogger("motorlab.store")


class _Listing(_StoreBase):
    """Walking a store: its keys, objects and links, what is anomalous, removal (for gc and verify)."""

    def _layout_dir(self, name: str) -> Path | None:
        """``root/name`` if it is a real directory (never a symlink), else None (warned)."""
        d = self.root / name
        try:
            if not stat.S_ISDIR(os.lstat(d).st_mode):
                log.warning("%s is not a directory (a symlink?); ignoring it", d)
                return None
        except FileNotFoundError:
            return None
        return d

    def keys(self) -> Iterable[str]:
        """Keys with a manifest file. A symlinked ``manifests/`` or ``manifests/ab/`` is not
        followed (so nothing — verify, gc — ever acts on files outside the store); it is
        reported as a warning and ``quarantine_links`` moves it aside."""
        d = self._layout_dir("manifests")
        if d is None:
            return
        for sub in sorted(d.iterdir()):
            if sub.is_symlink():
                log.warning("ignoring symlink %s in store %s (it points outside the store's layout)", sub, self.root)
                continue
            if len(sub.name) == 2 and sub.is_dir():
                for f in sorted(sub.glob("*.json")):
                    if HEX64.match(f.stem) and f.stem[:2] == sub.name:
                        yield f.stem

    def links(self) -> list[Path]:
        """Symlinks planted in the store's layout (below the root, not followed)."""
        out = []
        for dirpath, dirnames, filenames in os.walk(self.root, followlinks=False):
            for n in dirnames + filenames:
                p = Path(dirpath) / n
                if p.is_symlink():
                    out.append(p)
        return out

    def remove(self, key: str) -> bool:
        """Delete ``key``'s manifest (for GC) — never through a symlink (safepath rules)."""
        try:
            return safepath.unlink_manifest(self.root, self._man(key))
        except safepath.UnsafePath as e:
            log.warning("not removing %s: %s", key[:12], e)
            return False

    def remove_object(self, path: Path) -> bool:
        """Delete an object file (for GC): only a regular file whose name is a valid digest at
        its content address, reached through no symlink. Anything else is refused (logged)."""
        try:
            return safepath.unlink_object(self.root, Path(path))
        except safepath.UnsafePath as e:
            log.warning("%s", e)
            return False

    def manifest_mtime(self, key: str) -> float | None:
        try:
            return os.lstat(self._man(key)).st_mtime
        except OSError:
            return None

    def objects(self) -> Iterable[tuple[Path, os.stat_result]]:
        """(path, lstat) of every regular file at a valid object address. Never follows a
        symlink; anything else under ``objects/`` is not listed (``anomalies`` reports it)."""
        d = self._layout_dir("objects")
        if d is None:
            return
        for sub in sorted(os.listdir(d)):
            sd = d / sub
            try:
                if len(sub) != 2 or not stat.S_ISDIR(os.lstat(sd).st_mode):
                    continue
                names = sorted(os.listdir(sd))
            except OSError:
                continue
            for n in names:
                if not (HEX64.match(n) and n[:2] == sub):
                    continue
                try:
                    st = os.lstat(sd / n)
                except OSError:
                    continue
                if stat.S_ISREG(st.st_mode):
                    yield sd / n, st

    def anomalies(self) -> list[tuple[Path, str]]:
        """Entries at object addresses that are not regular files (a directory, a symlink, a
        FIFO): each makes its object unusable, so ``verify`` reports them and ``--repair``
        moves them to ``quarantine/``. Also a symlinked ``objects/`` or ``objects/ab``."""
        out: list[tuple[Path, str]] = []
        d = self.root / "objects"
        try:
            st = os.lstat(d)
        except FileNotFoundError:
            return out
        if not stat.S_ISDIR(st.st_mode):
            return [(d, "objects/ is not a directory (a symlink?)")]
        for sub in sorted(os.listdir(d)):
            sd = d / sub
            try:
                sst = os.lstat(sd)
            except OSError:
                continue
            if stat.S_ISLNK(sst.st_mode):
                out.append((sd, f"objects/{sub} is a symlink"))
                continue
            if len(sub) != 2 or not stat.S_ISDIR(sst.st_mode):
                continue
            for n in sorted(os.listdir(sd)):
                if not (HEX64.match(n) and n[:2] == sub):
                    continue
                try:
                    nst = os.lstat(sd / n)
                except OSError:
                    continue
                if stat.S_ISDIR(nst.st_mode):
                    out.append((sd / n, "a directory at an object's path"))
                elif stat.S_ISLNK(nst.st_mode):
                    out.append((sd / n, "a symlink at an object's path"))
                elif not stat.S_ISREG(nst.st_mode):
                    out.append((sd / n, "not a regular file at an object's path"))
        return out

    def quarantine_path(self, path: Path, reason: str) -> Path | None:
        """Move one entry below the root (a file, a directory or a symlink itself, never its
        target) to ``quarantine/`` with the reason; None if that is not possible."""
        if not self.writable:
            return None
        path = Path(path)
        try:
            rel = path.relative_to(self.root)
            parent = safepath.no_links(self.root, path.parent, "quarantine")
        except (ValueError, safepath.UnsafePath) as e:
            log.error("not quarantining %s: %s", path, e)
            return None
        dst_dir = self.root / "quarantine" / f"{rel.name}.{int(time.time())}.{uuid.uuid4().hex[:6]}"
        try:
            self._mkdirs(dst_dir)
            _write_file(dst_dir / "reason.txt", (f"{rel}: {reason}\n").encode())
            os.rename(path, dst_dir / rel.name)
            _fsync_dir(parent)
        except (OSError, CorruptEntry) as e:
            log.error("could not quarantine %s: %s", rel, e)
            return None
        log.warning("quarantined %s: %s", rel, reason)
        return dst_dir

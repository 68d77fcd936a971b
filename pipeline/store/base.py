"""What every part of :class:`~motorlab.pipeline.store.store.Store` stands on: the root, the
entry paths (``objects/ab/<digest>``, ``manifests/ab/<key>.json``), the symlink-refusing path
checks, atomic writes, and whether (and why not) the store may be written.

The store's jobs — reads, commits, leases, listing, exchange — are mixins over this base, each in
its own module; ``Store`` combines them.
"""
from __future__ import annotations

import json
import logging
import os
import re
import socket
import stat
import uuid
from pathlib import Path
from typing import Any

from motorlab.pipeline.core import bounded, safepath
from motorlab.pipeline.store.layout import (
    HEX64,
    LAYOUT,
    MARKER,
    STORE_FORMAT,
    CorruptEntry,
    StoreError,
    _fsync_dir,
    _read_nofollow,
    _write_file,
)

log = logging.getLogger("motorlab.store")


class _StoreBase:
    """The state and helpers shared by the store's mixins (see the module docstring)."""


    def __init__(self, root: str | os.PathLike, *, strict: bool | None = None,
                 readonly: str | None = None, lease_ttl: float = 60.0):
        self.root = Path(root).absolute()
        self.strict = strict if strict is not None else os.environ.get("MOTORLAB_STRICT") == "1"
        self.lease_ttl = lease_ttl
        self.locking = os.environ.get("MOTORLAB_NO_LOCKS") != "1"
        self._readonly_mode = readonly or os.environ.get("MOTORLAB_READONLY", "compute")
        self._verified_here: set[str] = set()
        self.host = socket.gethostname()
        self._writable: bool | None = None
        self._why: str | None = None
        #: the run-cache of a remote store (pipeline.remote.RunCache; None: local only)
        self.remote: Any = None

    def _obj(self, digest: str) -> Path:
        if not HEX64.match(digest):
            raise CorruptEntry("?" * 64, f"object name {digest!r} is not a sha256 digest")
        return self.root / "objects" / digest[:2] / digest

    def _man(self, key: str) -> Path:
        if not HEX64.match(key):
            raise StoreError(f"{key!r} is not a store key (64 hex digits)")
        return self.root / "manifests" / key[:2] / f"{key}.json"

    def manifest_path(self, key: str) -> Path:
        """Where ``key``'s manifest lives (raises StoreError unless ``key`` is 64 hex digits)."""
        return self._man(key)

    def object_path(self, digest: str) -> Path:
        """Where the object ``digest`` lives (raises CorruptEntry unless it is a sha256 digest)."""
        return self._obj(digest)

    def _safe(self, path: Path, key: str = "?" * 64, stage: str = "?") -> Path:
        """Refuse paths that leave the store or pass through symlinks (checked per component:
        :func:`safepath.first_link`, raised here as the entry's :class:`CorruptEntry`)."""
        try:
            link = safepath.first_link(self.root, path)
        except safepath.UnsafePath as e:
            raise CorruptEntry(key, f"path {e}", stage) from None
        if link is not None:
            raise CorruptEntry(key, f"{link.relative_to(self.root)} is a symlink", stage)
        return path

    def _first_link(self, path: Path) -> Path | None:
        """The first component of ``path`` below the root that is a symlink, if any (``None``
        also when a component cannot be examined)."""
        try:
            return safepath.first_link(self.root, path)
        except OSError:
            return None

    def _mkdirs(self, d: Path) -> Path:
        """mkdir -p below the root, refusing symlinked components; fsyncs parents of new dirs."""
        self._safe(d)
        missing = []
        cur = d
        while not cur.exists() and cur != self.root and self.root in cur.parents:
            missing.append(cur)
            cur = cur.parent
        d.mkdir(parents=True, exist_ok=True)
        self._safe(d)
        for m in reversed(missing):
            _fsync_dir(m.parent)
        return d

    def _tmp_name(self, label: str) -> Path:
        """A fresh path in tmp/ named so that clean_tmp can tell whether its writer is alive."""
        label = re.sub(r"[^A-Za-z0-9_-]", "_", label)[:24] or "t"
        return self._mkdirs(self.root / "tmp") / f"{label}.{self.host}.{os.getpid()}.{uuid.uuid4().hex[:12]}"

    def _atomic_write(self, path: Path, data: bytes) -> None:
        """Write a small file atomically (temp in tmp/, fsync, rename); refuses symlinks."""
        self._mkdirs(path.parent)
        tmp = self._tmp_name(path.stem)
        try:
            _write_file(tmp, data)
            self._safe(path)
            os.replace(tmp, path)
        finally:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass

    @property
    def writable(self) -> bool:
        if self._writable is None:
            kind = self.kind()
            if kind in ("foreign", "not a directory", "newer", "legacy"):
                self._why = self.kind_message(kind)
                (log.warning if kind == "legacy" else log.error)("%s; nothing will be written to it", self._why)
                self._writable = False
                return False
            try:
                self.root.mkdir(parents=True, exist_ok=True)
                probe = self._tmp_name("probe")
                _write_file(probe, b"")
                probe.unlink()
                if kind != "store":
                    self._write_marker()
                self._writable = True
            except (OSError, CorruptEntry):
                self._writable = False
        return self._writable

    def kind(self) -> str:
        """``store`` (marker present), ``legacy`` (an older store, recognised by its layout),
        ``new`` (missing or empty), ``foreign`` (a non-empty directory that is not a store),
        ``not a directory`` or ``newer`` (a marker of a format this version does not know)."""
        try:
            st = os.stat(self.root)
        except FileNotFoundError:
            return "new"
        except OSError:
            return "not a directory"
        if not stat.S_ISDIR(st.st_mode):
            return "not a directory"
        try:
            names = set(os.listdir(self.root))
        except OSError:
            return "foreign"
        if MARKER in names:
            try:
                info = bounded.loads_json(_read_nofollow(self.root / MARKER, 4096)[0])
            except (OSError, ValueError):
                return "foreign"
            if not isinstance(info, dict) or info.get("format") != STORE_FORMAT["format"]:
                return "foreign"
            return "store" if info.get("version") == STORE_FORMAT["version"] else "newer"
        if not names or names == {"tmp"}:
            return "new"     # (tmp/ only: a store being created by another writer, or a creation
            #                   killed before its marker; the marker is written before anything else)
        if names <= LAYOUT and all(stat.S_ISDIR(os.lstat(self.root / n).st_mode) for n in names):
            return "legacy"   # only a store's own directories (also: a store whose marker write failed)
        return "foreign"

    def kind_message(self, kind: str) -> str:
        if kind == "not a directory":
            return f"store {self.root} is not a directory"
        if kind == "newer":
            return f"store {self.root} has a format this Motorlab does not know ({MARKER})"
        if kind == "new":
            return f"store {self.root} does not exist (or is empty)"
        if kind == "legacy":
            return (f"{self.root} has a store's layout but no {MARKER} marker (a store of an older "
                    f"Motorlab?); nothing is written or deleted there until it is adopted once with "
                    f"`motorlab verify --adopt {self.root}`")
        return (f"{self.root} is not a Motorlab store (it has no {MARKER} marker and holds other "
                "files); point --store / MOTORLAB_STORE at a store or at a new directory")

    def require(self, verb: str, *, create: bool = False) -> None:
        """Raise StoreError unless the root is a marked store ``verb`` may act on (an unmarked
        older store is refused until ``adopt``); ``create``: a missing or empty directory
        becomes a store."""
        kind = self.kind()
        if kind == "store":
            return
        if kind == "new" and create:
            if self.writable:
                return
            raise StoreError(f"{verb}: store {self.root} is not writable")
        raise StoreError(f"{verb}: {self.kind_message(kind)}")

    def adopt(self) -> bool:
        """Write the marker into an older store (kind ``legacy``): the one explicit migration.
        True if it was written, False if the store was marked already; StoreError otherwise."""
        kind = self.kind()
        if kind == "store":
            return False
        if kind != "legacy":
            raise StoreError(f"verify --adopt: {self.kind_message(kind)}" if kind != "new"
                             else f"verify --adopt: {self.root} does not exist or is empty (nothing to adopt)")
        try:
            self._write_marker()
        except (OSError, CorruptEntry) as e:
            raise StoreError(f"verify --adopt: cannot write {MARKER} into {self.root} ({e})") from None
        self._writable = None
        return True

    def _write_marker(self) -> None:
        path = self.root / MARKER
        if not os.path.lexists(path):
            self._atomic_write(path, json.dumps(STORE_FORMAT).encode())
            _fsync_dir(self.root)

    @property
    def readonly_mode(self) -> str:
        """``compute`` (misses computed uncached) or ``fail`` (MOTORLAB_READONLY)."""
        return self._readonly_mode

    @property
    def why_not_writable(self) -> str:
        return self._why or f"store {self.root} is read-only"

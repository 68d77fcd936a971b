"""The store's layout on disk and its file-level primitives: constants, errors, durable writes,
reads that never follow a link or block on a special file."""
from __future__ import annotations

import errno
import hashlib
import logging
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

log = logging.getLogger("motorlab.store")


SCHEMA = "motorlab.manifest/1"
HEX64 = re.compile(r"^[0-9a-f]{64}\Z")
NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*\Z")
FORMATS = {"npz", "npy", "parquet", "json", "png", "svg", "mcap", "skops"}
KINDS = {"dict", "dataframe", "ndarray"}
MAX_MANIFEST = 16 << 20   # a manifest is small JSON; refuse to slurp anything bigger
MAX_RECORD = 16 << 20     # run / sweep / pin records likewise
MARKER = "motorlab-store.json"
STORE_FORMAT = {"format": "motorlab.store", "version": 1}
#: top-level entries of a store (a directory holding only these is a store of an older Motorlab)
LAYOUT = {"objects", "manifests", "index", "verified", "tmp", "locks", "quarantine", "runs",
          "sweeps", "pins", "validated", MARKER}


class StoreError(RuntimeError):
    """The store cannot do what was asked (read-only, disk full, bad path)."""


class CorruptEntry(StoreError):
    """An entry failed a check; it is quarantined (or, in strict mode, reported)."""

    def __init__(self, key: str, reason: str, stage: str = "?"):
        super().__init__(f"store entry {key[:12]} (stage {stage}) is bad: {reason}")
        self.key, self.reason, self.stage = key, reason, stage


@dataclass
class Entry:
    key: str
    manifest: dict[str, Any]

    @property
    def stage(self) -> str:
        return self.manifest.get("stage", "?")


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _write_file(path: Path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        view = memoryview(data)
        while view:
            n = os.write(fd, view)
            view = view[n:]
        os.fsync(fd)
    finally:
        os.close(fd)


class _NotRegular(OSError):
    """The path is not a regular file (a FIFO, a device, a directory, a symlink)."""


def _read_nofollow(path: Path, limit: int, *, mutable: bool = False) -> tuple[bytes, os.stat_result]:
    """Read at most ``limit`` bytes of a regular file without following a final symlink and
    without blocking on a FIFO; returns (data, fstat of the opened file). ``mutable``: the
    usual case returns a bytearray (what ``.npy`` parts decode in place from); else bytes
    (which BytesIO and bytes() share instead of copying)."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) \
        | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise _NotRegular(errno.ELOOP, "is a symlink", str(path)) from None
        raise
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise _NotRegular(errno.EINVAL, "not a regular file", str(path))
        if 0 < st.st_size <= limit and not mutable:   # the usual case, as bytes: one read
            b = os.read(fd, st.st_size)
            if len(b) == st.st_size and not os.read(fd, 1):
                return b, st
            os.lseek(fd, 0, os.SEEK_SET)
        elif 0 < st.st_size <= limit:   # as a bytearray: one read into a buffer of the right size
            buf = bytearray(st.st_size)
            view, n = memoryview(buf), 0
            while n < st.st_size:
                k = os.readv(fd, [view[n:]])
                if k == 0:
                    break
                n += k
            if n == st.st_size and not os.read(fd, 1):
                return cast(bytes, buf), st   # a bytearray (no copy): callers hash, slice and decode it
            os.lseek(fd, 0, os.SEEK_SET)
        chunks, n = [], 0
        while n < limit:
            b = os.read(fd, min(1 << 22, limit - n))
            if not b:
                break
            chunks.append(b)
            n += len(b)
        return b"".join(chunks), st
    finally:
        os.close(fd)


def _file_digest(path: Path) -> str | None:
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return None
    h = hashlib.sha256()
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        while True:
            b = os.read(fd, 1 << 22)
            if not b:
                break
            h.update(b)
    finally:
        os.close(fd)
    return h.hexdigest()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True

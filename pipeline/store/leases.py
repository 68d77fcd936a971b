"""Leases that avoid duplicate work between concurrent runs (correctness never needs them)."""
from __future__ import annotations

import json
import logging
import os
import threading
import time
from pathlib import Path

from motorlab.pipeline.core import bounded
from motorlab.pipeline.store.base import _StoreBase
from motorlab.pipeline.store.layout import HEX64, CorruptEntry, StoreError, _pid_alive, _read_nofollow

log = logging.getLogger("motorlab.store")


class _Leases(_StoreBase):
    """Leases that avoid duplicate work between concurrent runs (correctness never needs them)."""

    def acquire(self, key: str) -> "Lease | None":
        """Try to take the lease for computing ``key``; None if someone live holds it."""
        if not self.locking or not self.writable:
            return Lease(None)
        if not HEX64.match(key):
            raise StoreError(f"{key!r} is not a store key (64 hex digits)")
        try:
            d = self._mkdirs(self.root / "locks")
        except (OSError, CorruptEntry):
            return Lease(None)
        path = d / f"{key}.lease"
        body = json.dumps({"host": self.host, "pid": os.getpid(), "started": time.time()})
        for _ in range(2):
            try:
                fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o644)
            except FileExistsError:
                if self._stale(path):
                    try:
                        path.unlink()
                    except FileNotFoundError:
                        pass
                    continue
                return None
            except OSError:
                return Lease(None)
            with os.fdopen(fd, "w") as f:
                f.write(body)
            return Lease(path, heartbeat=self.lease_ttl / 4)
        return None

    def _stale(self, path: Path) -> bool:
        try:
            info = bounded.loads_json(_read_nofollow(path, 4096)[0])
            age = time.time() - os.lstat(path).st_mtime
        except (OSError, ValueError):
            return True
        if info.get("host") == self.host and not _pid_alive(int(info.get("pid", -1))):
            return True
        return age > self.lease_ttl

    def lease_holder_alive(self, key: str) -> bool:
        path = self.root / "locks" / f"{key}.lease"
        return os.path.lexists(path) and not self._stale(path)


class Lease:
    """A held lease; refreshes its mtime in a thread so others see it is alive."""

    def __init__(self, path: Path | None, heartbeat: float = 15.0):
        self.path = path
        self._stop = threading.Event()
        self._t = None
        if path is not None:
            self._t = threading.Thread(target=self._beat, args=(heartbeat,), daemon=True)
            self._t.start()

    def _beat(self, every: float) -> None:
        path = self.path
        while path is not None and not self._stop.wait(every):
            try:
                os.utime(path)
            except OSError:
                return

    def release(self) -> None:
        self._stop.set()
        if self.path is not None:
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()

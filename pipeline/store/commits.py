"""Committing entries: objects placed by rename, the manifest hard-linked last (first writer wins),
the per-stage index, cleaning what dead writers left in ``tmp/``."""
from __future__ import annotations

import errno
import hashlib
import json
import logging
import os
import shutil
import stat
import time
from pathlib import Path
from typing import Any

from motorlab.pipeline.core import bounded
from motorlab.pipeline.store.layout import (
    FORMATS,
    KINDS,
    MAX_MANIFEST,
    NAME,
    SCHEMA,
    CorruptEntry,
    StoreError,
    _file_digest,
    _fsync_dir,
    _pid_alive,
    _read_nofollow,
    _write_file,
)
from motorlab.pipeline.store.listing import _Listing
from motorlab.pipeline.store.reads import _Reads
from motorlab.pipeline.store.serialize import Part

log = logging.getLogger("motorlab.store")


class _Commits(_Reads, _Listing):
    """Committing entries: objects placed by rename, the manifest hard-linked last (first writer wins),"""

    def _tmpdir(self, key: str) -> Path:
        d = self._tmp_name(key[:16])
        d.mkdir()
        return d

    def _place_object(self, digest: str, staged: Path) -> None:
        """Move a staged, fsynced blob to objects/; reuse an existing one only if it is intact."""
        dst = self._obj(digest)
        self._mkdirs(dst.parent)   # refuses a symlinked objects/ or objects/ab/
        try:
            st = os.lstat(dst)
        except FileNotFoundError:
            st = None
        if st is not None and stat.S_ISREG(st.st_mode) and st.st_size == staged.stat().st_size:
            if self._stamped(digest, st) or _file_digest(dst) == digest:
                try:  # refresh: GC only removes unreferenced objects older than its window
                    os.utime(dst, follow_symlinks=False)
                except OSError:
                    pass
                return
            log.warning("object %s in %s does not match its digest; replacing it", digest[:12], self.root)
        if st is not None and stat.S_ISDIR(st.st_mode):
            log.warning("objects/%s/%s in %s is a directory; moving it to quarantine/", digest[:2], digest, self.root)
            if self.quarantine_path(dst, "a directory at an object's path") is None:
                raise CorruptEntry("?" * 64, f"objects/{digest[:2]}/{digest} is a directory "
                                   "(run `motorlab verify --repair`)")
        os.replace(staged, dst)   # atomic; also replaces a truncated / flipped / symlinked object
        _fsync_dir(dst.parent)
        try:
            self._stamp(digest, os.lstat(dst))
        except OSError:
            pass

    def commit(self, key: str, kind: str, parts: list[Part], meta: dict[str, Any]) -> dict[str, Any]:
        """Atomically commit parts under ``key``; returns the manifest that is in the store.
        With a run-cache that pushes (``remote.push``), the entry then goes to the remote too."""
        manifest = self._commit(key, kind, parts, meta)
        if self.remote is not None:
            self.remote.send(self, [key])
        return manifest

    def _commit(self, key: str, kind: str, parts: list[Part], meta: dict[str, Any]) -> dict[str, Any]:
        stage = meta.get("stage", "?")
        if not self.writable:
            raise StoreError(f"{self.why_not_writable}; stage {stage} was not cached")
        if kind not in KINDS:
            raise StoreError(f"unknown kind {kind!r}")
        tmp = None
        try:
            tmp = self._tmpdir(key)
            outputs = self._stage_objects(tmp, parts, stage)
            manifest = {"schema": SCHEMA, "key": key, "kind": kind, "outputs": outputs, **meta}
            mtmp = tmp / "manifest.json"
            _write_file(mtmp, json.dumps(manifest, sort_keys=True, indent=1).encode())
            final = self._man(key)
            self._mkdirs(final.parent)
            for _attempt in range(3):
                self._safe(final, key, stage)
                try:
                    os.link(mtmp, final)
                except FileExistsError:
                    winner = self._adopt_winner(key, manifest)
                    if winner is not None:
                        return winner
                    continue      # the winner was bad and is quarantined: try to commit ours
                except OSError as e:
                    if e.errno in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
                        os.replace(mtmp, final)  # no hard links here: last complete writer wins
                    else:
                        raise
                _fsync_dir(final.parent)
                self._update_index(manifest)
                return manifest
            raise StoreError(f"stage {stage}: could not commit {key[:12]} to store {self.root} "
                             "(concurrent writers kept leaving bad entries)")
        except CorruptEntry as e:
            raise StoreError(f"stage {stage}: refusing to write into store {self.root}: {e.reason}") from None
        except OSError as e:
            if e.errno in (errno.ENOSPC, errno.EDQUOT):
                raise StoreError(f"disk full writing stage {stage} to store {self.root}; "
                                 "nothing was committed") from None
            if e.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
                self._writable = False
                raise StoreError(f"store {self.root} is not writable ({e.strerror}); "
                                 f"stage {stage} was not cached") from None
            raise StoreError(f"stage {stage}: could not write to store {self.root}: "
                             f"{type(e).__name__}: {e}") from None
        finally:
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)

    def _stage_objects(self, tmp: Path, parts: list[Part], stage: str) -> list[dict[str, Any]]:
        """Write each part to ``tmp`` (fsynced), place it as a content-addressed object, and
        return the manifest's ``outputs`` list."""
        outputs = []
        staged = []
        for p in parts:
            if not NAME.match(p.name) or p.format not in FORMATS:
                raise StoreError(f"stage {stage}: bad output name/format {p.name!r}/{p.format!r}")
            d = hashlib.sha256(p.data).hexdigest()
            f = tmp / d
            if not f.exists():
                _write_file(f, p.data)
                staged.append((d, f))
            outputs.append({"name": p.name, "format": p.format, "digest": d, "size": len(p.data)})
        _fsync_dir(tmp)
        for d, f in staged:
            self._place_object(d, f)
        return outputs

    def _adopt_winner(self, key: str, mine: dict[str, Any]) -> dict[str, Any] | None:
        """Another writer committed ``key`` first: verify and use its entry; None if it was bad
        (then it is quarantined and the caller may commit its own)."""
        try:
            self.check(key, full=True)
            m = self.manifest(key)
            if m is None:
                return None
            log.info("key %s was committed by another writer first; using it", key[:12])
            return m
        except KeyError:
            return None
        except CorruptEntry as e:
            self.quarantine(key, f"replaced: {e.reason}")
            return None

    def update_index(self, manifest: dict[str, Any]) -> None:
        """Record ``manifest``'s key as the latest of its stage name (for ``plan`` reasons)."""
        self._update_index(manifest)

    def _update_index(self, manifest: dict[str, Any]) -> None:
        stage = manifest.get("index_as") or manifest.get("stage")   # (the name is hashed for the file name)
        if not isinstance(stage, str) or not stage or len(stage) > 512:
            return
        try:
            fname = hashlib.sha256(stage.encode()).hexdigest()[:24] + ".json"
            self._atomic_write(self.root / "index" / fname,
                               json.dumps({"stage": manifest.get("stage", stage), "index_as": stage,
                                           "key": manifest["key"],
                                           "components": manifest.get("components", {})}).encode())
        except (OSError, CorruptEntry):
            pass

    def latest(self, stage: str) -> dict[str, Any] | None:
        """The components of the latest key committed for a stage name, if any."""
        fname = hashlib.sha256(stage.encode()).hexdigest()[:24] + ".json"
        try:
            p = self._safe(self.root / "index" / fname)
            return bounded.loads_json(_read_nofollow(p, MAX_MANIFEST)[0])
        except (OSError, ValueError, CorruptEntry):
            return None

    def clean_tmp(self, max_age: float = 86400.0) -> int:
        """Remove temp dirs/files of dead writers on this host (or older than max_age).

        Returns the count. Never follows symlinks: a symlinked ``tmp/`` is refused (and
        reported), a symlink inside it is unlinked, not followed."""
        d = self.root / "tmp"
        if not self.writable:
            return 0
        try:
            st = os.lstat(d)
        except FileNotFoundError:
            return 0
        if not stat.S_ISDIR(st.st_mode):
            log.error("%s is not a directory (a symlink?); not cleaning it", d)
            return 0
        n = 0
        for p in d.iterdir():
            parts = p.name.split(".")
            try:
                host, pid = ".".join(parts[1:-2]), int(parts[-2])
            except (ValueError, IndexError):
                host, pid = "", -1
            if host == self.host and pid == os.getpid():
                continue
            try:
                pst = os.lstat(p)
                age = time.time() - pst.st_mtime
            except OSError:
                continue
            dead = (host == self.host and pid > 0 and not _pid_alive(pid)) or age > max_age
            if dead:
                if stat.S_ISDIR(pst.st_mode):
                    shutil.rmtree(p, ignore_errors=True)
                else:
                    try:
                        os.unlink(p)
                    except OSError:
                        pass
                n += 1
        if n:
            log.warning("removed %d leftover temp file(s) of interrupted writers in %s", n, d)
        return n

"""The content-addressed artifact store.

Layout under the store root::

    objects/ab/<sha256>          immutable blobs (content-addressed)
    manifests/ab/<key>.json      one manifest per stage key (written last: its presence = commit)
    index/<stage>.json           the latest key committed for a stage name (for `plan` reasons)
    verified/<sha256>            "digest checked" stamps (size, mtime, inode) — verification on first use
    tmp/                         in-flight commits; leftovers of dead writers are cleaned up
    locks/<key>.lease            leases that avoid duplicate work (correctness never needs them)
    quarantine/                  entries found bad, moved aside with the reason
    runs/<run>.json              run records (GC roots); sweeps/<sweep>/<job>.json job records
    pins/<name>                  pinned keys (GC roots)

Commit protocol: write parts into ``tmp/<unique>/``, fsync each, move each into ``objects/`` by
rename, write the manifest into the temp dir, fsync, then hard-link it to its final name (which
fails if another writer got there first: the first complete writer wins; the loser verifies the
winner and uses it), fsync the directory. A key without a valid manifest does not exist.
"""
from __future__ import annotations

import errno
import hashlib
import json
import logging
import os
import re
import shutil
import socket
import stat
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from pipeline.serialize import FormatError, Part, check_magic, decode

log = logging.getLogger("motorlab.store")

SCHEMA = "motorlab.manifest/1"
HEX64 = re.compile(r"^[0-9a-f]{64}$")
NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
FORMATS = {"npz", "parquet", "json", "png", "svg", "mcap", "skops"}
KINDS = {"dict", "dataframe", "ndarray"}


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


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class Store:
    """A local (or shared-filesystem) content-addressed store rooted at ``root``."""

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

    # -- paths -------------------------------------------------------------------------------
    def _obj(self, digest: str) -> Path:
        if not HEX64.match(digest):
            raise CorruptEntry("?" * 64, f"object name {digest!r} is not a sha256 digest")
        return self.root / "objects" / digest[:2] / digest

    def _man(self, key: str) -> Path:
        if not HEX64.match(key):
            raise StoreError(f"{key!r} is not a store key (64 hex digits)")
        return self.root / "manifests" / key[:2] / f"{key}.json"

    def _safe(self, path: Path) -> Path:
        """Refuse paths that leave the store or pass through symlinks."""
        rel = path.relative_to(self.root)
        cur = self.root
        for part in rel.parts:
            cur = cur / part
            try:
                st = os.lstat(cur)
            except FileNotFoundError:
                return path
            if stat.S_ISLNK(st.st_mode):
                raise CorruptEntry("?" * 64, f"{cur.relative_to(self.root)} is a symlink")
        return path

    @property
    def writable(self) -> bool:
        if self._writable is None:
            try:
                self.root.mkdir(parents=True, exist_ok=True)
                probe = self.root / f".probe-{uuid.uuid4().hex}"
                probe.write_bytes(b"")
                probe.unlink()
                self._writable = True
            except OSError:
                self._writable = False
        return self._writable

    # -- reading -----------------------------------------------------------------------------
    def manifest(self, key: str) -> dict[str, Any] | None:
        """The manifest of ``key`` after schema checks, or None if absent. Raises CorruptEntry."""
        path = self._man(key)
        try:
            self._safe(path)
            st = os.lstat(path)
        except FileNotFoundError:
            return None
        if not stat.S_ISREG(st.st_mode):
            raise CorruptEntry(key, "manifest is not a regular file")
        try:
            m = json.loads(path.read_bytes())
        except FileNotFoundError:
            return None
        except (ValueError, UnicodeDecodeError) as e:
            raise CorruptEntry(key, f"manifest is not valid JSON ({e})") from None
        self._check_manifest(key, m)
        return m

    @staticmethod
    def _check_manifest(key: str, m: Any) -> None:
        def bad(why: str):
            raise CorruptEntry(key, f"manifest {why}", m.get("stage", "?") if isinstance(m, dict) else "?")

        if not isinstance(m, dict) or m.get("schema") != SCHEMA:
            bad("has the wrong schema")
        if m.get("key") != key:
            bad(f"names key {str(m.get('key'))[:12]}, not its own")
        if m.get("kind") not in KINDS:
            bad(f"has unknown kind {m.get('kind')!r}")
        outs = m.get("outputs")
        if not isinstance(outs, list) or not outs:
            bad("lists no outputs")
        for o in outs:
            if not isinstance(o, dict):
                bad("has a malformed output")
            name, dig, fmt, size = o.get("name"), o.get("digest"), o.get("format"), o.get("size")
            if not isinstance(name, str) or not NAME.match(name):
                bad(f"has an unsafe output name {name!r}")
            if not isinstance(dig, str) or not HEX64.match(dig):
                bad(f"has an output digest that is not sha256 hex: {dig!r}")
            if fmt not in FORMATS:
                bad(f"has unknown format {fmt!r}")
            if not isinstance(size, int) or size < 0:
                bad("has a bad size")

    def _read_object(self, key: str, stage: str, o: dict[str, Any], *, full: bool) -> bytes:
        path = self._safe(self._obj(o["digest"]))
        try:
            st = os.lstat(path)
        except FileNotFoundError:
            raise CorruptEntry(key, f"object {o['digest'][:12]} ({o['name']}) is missing", stage) from None
        if not stat.S_ISREG(st.st_mode):
            raise CorruptEntry(key, f"object {o['digest'][:12]} is not a regular file", stage)
        if st.st_size != o["size"]:
            raise CorruptEntry(key, f"object {o['name']} has {st.st_size} bytes, manifest says {o['size']}", stage)
        try:
            with open(path, "rb") as f:
                data = f.read()
        except FileNotFoundError:
            raise CorruptEntry(key, f"object {o['digest'][:12]} vanished", stage) from None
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
            return self._stamp_path(digest).read_text() == f"{st.st_size} {st.st_mtime_ns} {st.st_ino}"
        except (OSError, UnicodeDecodeError):
            return False

    def _stamp(self, digest: str, st: os.stat_result) -> None:
        self._verified_here.add(digest)
        if not self.writable:
            return
        try:
            p = self._stamp_path(digest)
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = p.with_name(f".{digest}.{uuid.uuid4().hex}")
            tmp.write_text(f"{st.st_size} {st.st_mtime_ns} {st.st_ino}")
            os.replace(tmp, p)
        except OSError:
            pass

    def load(self, key: str, *, full_verify: bool = False) -> Any:
        """Load the value stored under ``key``. Raises KeyError if absent, CorruptEntry if bad."""
        m = self.manifest(key)
        if m is None:
            raise KeyError(key)
        parts = [(o["name"], o["format"], self._read_object(key, m.get("stage", "?"), o, full=full_verify))
                 for o in m["outputs"]]
        try:
            return decode(m["kind"], parts)
        except FormatError as e:
            raise CorruptEntry(key, str(e), m.get("stage", "?")) from None

    def check(self, key: str, *, full: bool = True) -> None:
        """Raise CorruptEntry unless ``key``'s manifest and objects are intact (and decodable)."""
        self.load(key, full_verify=full)

    def has(self, key: str) -> bool:
        """True if ``key`` has a valid manifest whose objects exist with the right sizes."""
        m = self.manifest(key)
        if m is None:
            return False
        for o in m["outputs"]:
            try:
                st = os.lstat(self._safe(self._obj(o["digest"])))
            except FileNotFoundError:
                raise CorruptEntry(key, f"object {o['digest'][:12]} ({o['name']}) is missing", m.get("stage", "?"))
            if not stat.S_ISREG(st.st_mode) or st.st_size != o["size"]:
                raise CorruptEntry(key, f"object {o['name']} has the wrong size or type", m.get("stage", "?"))
        return True

    # -- quarantine ------------------------------------------------------------------------------
    def quarantine(self, key: str, reason: str) -> Path | None:
        """Move a bad manifest aside (its objects stay; GC removes unreferenced ones)."""
        src = self._man(key)
        dst_dir = self.root / "quarantine" / f"{key}.{int(time.time())}.{uuid.uuid4().hex[:6]}"
        try:
            dst_dir.mkdir(parents=True, exist_ok=True)
            (dst_dir / "reason.txt").write_text(reason + "\n")
            os.replace(src, dst_dir / "manifest.json")
        except FileNotFoundError:
            pass
        except OSError as e:
            log.error("could not quarantine %s: %s", key[:12], e)
            return None
        log.warning("quarantined store entry %s: %s", key[:12], reason)
        return dst_dir

    # -- writing -----------------------------------------------------------------------------
    def _tmpdir(self, key: str) -> Path:
        d = self.root / "tmp" / f"{key[:16]}.{self.host}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
        d.mkdir(parents=True)
        return d

    def commit(self, key: str, kind: str, parts: list[Part], meta: dict[str, Any]) -> dict[str, Any]:
        """Atomically commit parts under ``key``; returns the manifest that is in the store."""
        if not self.writable:
            raise StoreError(f"store {self.root} is read-only")
        tmp = None
        try:
            tmp = self._tmpdir(key)
            outputs = []
            staged = []
            for p in parts:
                d = hashlib.sha256(p.data).hexdigest()
                f = tmp / d
                if not f.exists():
                    _write_file(f, p.data)
                staged.append((d, f))
                outputs.append({"name": p.name, "format": p.format, "digest": d, "size": len(p.data)})
            for d, f in staged:
                dst = self._obj(d)
                dst.parent.mkdir(parents=True, exist_ok=True)
                if dst.exists() and dst.stat().st_size == f.stat().st_size and not dst.is_symlink():
                    continue
                if f.exists():
                    os.replace(f, dst)
                _fsync_dir(dst.parent)
            manifest = {"schema": SCHEMA, "key": key, "kind": kind, "outputs": outputs, **meta}
            mtmp = tmp / "manifest.json"
            _write_file(mtmp, json.dumps(manifest, sort_keys=True, indent=1).encode())
            final = self._man(key)
            final.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.link(mtmp, final)
            except FileExistsError:
                return self._adopt_winner(key, manifest)
            except OSError as e:
                if e.errno in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV):
                    os.replace(mtmp, final)  # no hard links here: last complete writer wins
                else:
                    raise
            _fsync_dir(final.parent)
            self._update_index(manifest)
            return manifest
        except OSError as e:
            if e.errno in (errno.ENOSPC, errno.EDQUOT):
                raise StoreError(f"disk full writing stage {meta.get('stage', '?')} to store {self.root}; "
                                 "nothing was committed") from None
            if e.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
                self._writable = False
                raise StoreError(f"store {self.root} is not writable ({e.strerror}); "
                                 f"stage {meta.get('stage', '?')} was not cached") from None
            raise
        finally:
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)

    def _adopt_winner(self, key: str, mine: dict[str, Any]) -> dict[str, Any]:
        try:
            self.check(key, full=True)
            m = self.manifest(key)
            assert m is not None
            log.info("key %s was committed by another writer first; using it", key[:12])
            return m
        except CorruptEntry as e:
            self.quarantine(key, f"replaced: {e.reason}")
            raise StoreError(f"a concurrent writer left a bad entry for {key[:12]}; it was quarantined, rerun") from None

    def _update_index(self, manifest: dict[str, Any]) -> None:
        stage = manifest.get("stage")
        if not isinstance(stage, str) or not NAME.match(stage.replace("[", "_").replace("]", "_").replace("=", "_").replace(",", "_").replace(".", "_").replace("-", "_")):
            return
        try:
            d = self.root / "index"
            d.mkdir(parents=True, exist_ok=True)
            fname = hashlib.sha256(stage.encode()).hexdigest()[:24] + ".json"
            tmp = d / f".{fname}.{uuid.uuid4().hex}"
            tmp.write_text(json.dumps({"stage": stage, "key": manifest["key"],
                                       "components": manifest.get("components", {})}))
            os.replace(tmp, d / fname)
        except OSError:
            pass

    def latest(self, stage: str) -> dict[str, Any] | None:
        """The components of the latest key committed for a stage name, if any."""
        fname = hashlib.sha256(stage.encode()).hexdigest()[:24] + ".json"
        try:
            return json.loads((self.root / "index" / fname).read_text())
        except (OSError, ValueError):
            return None

    # -- temp cleanup ------------------------------------------------------------------------------
    def clean_tmp(self, max_age: float = 86400.0) -> int:
        """Remove temp dirs of dead writers on this host (or older than max_age). Returns count."""
        d = self.root / "tmp"
        if not d.is_dir() or not self.writable:
            return 0
        n = 0
        for p in d.iterdir():
            parts = p.name.split(".")
            try:
                host, pid = ".".join(parts[1:-2]), int(parts[-2])
            except (ValueError, IndexError):
                host, pid = "", -1
            try:
                age = time.time() - p.lstat().st_mtime
            except OSError:
                continue
            dead = (host == self.host and not _pid_alive(pid)) or age > max_age
            if dead:
                shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
                n += 1
        if n:
            log.warning("removed %d leftover temp dir(s) of interrupted writers in %s", n, d)
        return n

    # -- leases ----------------------------------------------------------------------------------
    def acquire(self, key: str) -> "Lease | None":
        """Try to take the lease for computing ``key``; None if someone live holds it."""
        if not self.locking or not self.writable:
            return Lease(None)
        d = self.root / "locks"
        d.mkdir(parents=True, exist_ok=True)
        path = d / f"{key}.lease"
        body = json.dumps({"host": self.host, "pid": os.getpid(), "started": time.time()})
        for _ in range(2):
            try:
                fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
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
            info = json.loads(path.read_text())
            age = time.time() - path.stat().st_mtime
        except (OSError, ValueError):
            return True
        if info.get("host") == self.host and not _pid_alive(int(info.get("pid", -1))):
            return True
        return age > self.lease_ttl

    def lease_holder_alive(self, key: str) -> bool:
        path = self.root / "locks" / f"{key}.lease"
        return path.exists() and not self._stale(path)

    # -- enumeration -----------------------------------------------------------------------------
    def keys(self) -> Iterable[str]:
        d = self.root / "manifests"
        if not d.is_dir():
            return
        for sub in sorted(d.iterdir()):
            if sub.is_dir():
                for f in sorted(sub.glob("*.json")):
                    yield f.stem

    def write_record(self, relpath: str, record: dict[str, Any]) -> Path | None:
        """Write a small JSON record (run or sweep job) atomically; never raises."""
        if not self.writable:
            return None
        p = self.root / relpath
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = p.with_name(f".{p.name}.{uuid.uuid4().hex}")
            tmp.write_text(json.dumps(record, sort_keys=True, indent=1, default=str))
            os.replace(tmp, p)
            return p
        except OSError as e:
            log.warning("could not write record %s: %s", relpath, e)
            return None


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
        while not self._stop.wait(every):
            try:
                os.utime(self.path)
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

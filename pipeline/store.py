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
    validated/<digest>           stamps of config subtrees already checked (pipeline.app)
    pins/<name>                  pinned keys (GC roots); <name> is a plain name (pipeline.safepath)
    motorlab-store.json          the marker: {"format": "motorlab.store", "version": 1}

The marker is written when the store is created (its first write into a missing or empty
directory). ``gc``, ``verify --repair`` and ``import`` refuse a directory without it, so they can
never act on a directory that is not a store (a git repository, a home directory). A store made
by an older Motorlab has no marker; it is recognised by its layout (nothing at its top level but
directories named as above) and gets its marker on its first write.
A non-empty directory that is neither is never written to.

Commit protocol: write parts into ``tmp/<unique>/``, fsync each, move each into ``objects/`` by
rename, write the manifest into the temp dir, fsync, then hard-link it to its final name (which
fails if another writer got there first: the first complete writer wins; the loser verifies the
winner and uses it), fsync the directory. A key without a valid manifest does not exist.

Safety rules (RELIABILITY.md promises 5 and 9):

* Nothing is read or written through a symlink inside the store: every path below the root is
  checked component by component (``_safe``) and files are opened with ``O_NOFOLLOW``.
* Every temporary file (commits, stamps, index and run records, the writability probe) lives in
  ``tmp/`` and is named ``<label>.<host>.<pid>.<random>``, so ``clean_tmp`` can remove what a
  killed writer left behind.
* An object that already exists is reused only after its digest is checked (or its stamp is
  valid); a bad one is replaced. Reusing an object or reading an entry refreshes its mtime, so
  ``motorlab gc`` (which keeps recent manifests and objects) keeps what running jobs use.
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

from motorlab.pipeline import safepath
from motorlab.pipeline.serialize import FormatError, Part, check_magic, decode

log = logging.getLogger("motorlab.store")

SCHEMA = "motorlab.manifest/1"
HEX64 = re.compile(r"^[0-9a-f]{64}$")
NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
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
                return buf, st   # bytes-like; callers hash, slice and decode it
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
        self._why: str | None = None
        #: the run-cache of a remote store (pipeline.remote.RunCache; None: local only)
        self.remote = None

    # -- paths -------------------------------------------------------------------------------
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
        """Refuse paths that leave the store or pass through symlinks (checked per component)."""
        try:
            rel = path.relative_to(self.root)
        except ValueError:
            raise CorruptEntry(key, f"path {path} is outside the store", stage) from None
        if any(p in ("..", "") for p in rel.parts):
            raise CorruptEntry(key, f"path {rel} leaves the store", stage)
        cur = self.root
        for part in rel.parts:
            cur = cur / part
            try:
                st = os.lstat(cur)
            except (FileNotFoundError, NotADirectoryError):
                return path
            if stat.S_ISLNK(st.st_mode):
                raise CorruptEntry(key, f"{cur.relative_to(self.root)} is a symlink", stage)
        return path

    def _first_link(self, path: Path) -> Path | None:
        """The first component of ``path`` below the root that is a symlink, if any."""
        cur = self.root
        for part in path.relative_to(self.root).parts:
            cur = cur / part
            try:
                if stat.S_ISLNK(os.lstat(cur).st_mode):
                    return cur
            except OSError:
                return None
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
            if kind in ("foreign", "not a directory", "newer"):
                self._why = self.kind_message(kind)
                log.error("%s; nothing will be written to it", self._why)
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

    # -- what the root is --------------------------------------------------------------------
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
                info = json.loads(_read_nofollow(self.root / MARKER, 4096)[0])
            except (OSError, ValueError):
                return "foreign"
            if not isinstance(info, dict) or info.get("format") != STORE_FORMAT["format"]:
                return "foreign"
            return "store" if info.get("version") == STORE_FORMAT["version"] else "newer"
        if not names:
            return "new"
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
        return (f"{self.root} is not a Motorlab store (it has no {MARKER} marker and holds other "
                "files); point --store / MOTORLAB_STORE at a store or at a new directory")

    def require(self, verb: str, *, create: bool = False) -> None:
        """Raise StoreError unless the root is a store ``verb`` may act on. A legacy store gets
        its marker now (if writable); ``create``: a missing or empty directory becomes a store."""
        kind = self.kind()
        if kind == "store":
            return
        if kind == "legacy" or (kind == "new" and create):
            if self.writable:
                return
            if kind == "legacy":
                return            # a read-only old store: verify (without --repair) still reads it
            raise StoreError(f"{verb}: store {self.root} is not writable")
        raise StoreError(f"{verb}: {self.kind_message(kind)}")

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

    # -- reading -----------------------------------------------------------------------------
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
            m = json.loads(raw)
        except (ValueError, UnicodeDecodeError) as e:
            raise CorruptEntry(key, f"manifest is not valid JSON ({e})", self._guess_stage(key, raw)) from None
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
                        rec = json.loads(_read_nofollow(f, MAX_MANIFEST)[0])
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
        Store._check_manifest(key, m)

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

    # -- quarantine ------------------------------------------------------------------------------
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

    # -- writing -----------------------------------------------------------------------------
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
            return json.loads(_read_nofollow(p, MAX_MANIFEST)[0])
        except (OSError, ValueError, CorruptEntry):
            return None

    # -- temp cleanup ------------------------------------------------------------------------------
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

    # -- leases ----------------------------------------------------------------------------------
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
            info = json.loads(_read_nofollow(path, 4096)[0])
            age = time.time() - os.lstat(path).st_mtime
        except (OSError, ValueError):
            return True
        if info.get("host") == self.host and not _pid_alive(int(info.get("pid", -1))):
            return True
        return age > self.lease_ttl

    def lease_holder_alive(self, key: str) -> bool:
        path = self.root / "locks" / f"{key}.lease"
        return os.path.lexists(path) and not self._stale(path)

    # -- enumeration -----------------------------------------------------------------------------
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

    # -- pins and records ----------------------------------------------------------------------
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
                    rec = json.loads(raw)
                except (OSError, ValueError) as e:
                    log.warning("skipping unreadable record %s: %s", p.relative_to(self.root), e)
                    continue
                if isinstance(rec, dict):
                    yield p, st.st_mtime, rec

    # -- staging (import) ------------------------------------------------------------------------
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

"""The remote's primitives — paths, bounded reads, conditional writes, listing, records — on
which :mod:`~motorlab.pipeline.store.sync` builds push, pull and verify, and
:class:`~motorlab.pipeline.store.remote.Remote` combines them (the layout and the trust model:
:mod:`~motorlab.pipeline.store.remote`)."""
from __future__ import annotations

import concurrent.futures as cf
import errno
import hashlib
import json
import logging
import os
import re
import socket
import stat
import time
import uuid
from pathlib import Path
from typing import Iterable

from motorlab.pipeline.core import safepath
from motorlab.pipeline.store import manifest_schema
from motorlab.pipeline.store.remote_fs import (
    CHUNK,
    LIST_OVER,
    SMALL,
    WORKERS_ENV,
    NotAFile,
    RemoteError,
    _explain,
    _filesystem,
    _is_exists,
    parse_url,
    redact,
)
from motorlab.pipeline.store.store import (
    HEX64,
    MARKER,
    MAX_MANIFEST,
    MAX_RECORD,
    STORE_FORMAT,
    CorruptEntry,
    StoreError,
    _pid_alive,
)

log = logging.getLogger("motorlab.remote")


class _RemoteBase:
    """One remote store's files (see the module docstring)."""

    def __init__(self, name: str, url: str, *, workers: int | None = None):
        self.name, self.url = name, url
        self.scheme, self.root = parse_url(name, url)
        self._fs = None   # made on first use: a cached pull never imports the backend
        try:
            self.workers = int(workers or os.environ.get(WORKERS_ENV, "16"))
        except ValueError:
            raise RemoteError(f"${WORKERS_ENV} must be a positive integer") from None
        self.local = self.scheme == "file"
        self.conditional = not self.local   # S3/GCS: If-None-Match / mode="create" where supported
        self._checked = False
        #: entries a pull refused (an object altered or missing on the remote): a later push of
        #: the same key from this process replaces them (their manifest is overwritten)
        self.bad_keys: set[str] = set()

    @property
    def fs(self):
        if self._fs is None:
            self._fs = _filesystem(self.name, self.scheme)
        return self._fs

    def __repr__(self) -> str:
        return f"Remote({self.name}, {redact(self.url)})"

    def fail(self, e: BaseException | str) -> RemoteError:
        msg = e if isinstance(e, str) else _explain(e, self)
        return RemoteError(f"remote {self.name} ({redact(self.url)}): {redact(msg)}")

    # -- paths -----------------------------------------------------------------------------
    def _p(self, rel: str) -> str:
        return f"{self.root}/{rel}" if self.root != "/" else f"/{rel}"

    @staticmethod
    def obj_rel(digest: str) -> str:
        if not HEX64.match(digest):
            raise CorruptEntry("?" * 64, f"object name {digest!r} is not a sha256 digest")
        return f"objects/{digest[:2]}/{digest}"

    @staticmethod
    def man_rel(key: str) -> str:
        if not HEX64.match(key):
            raise StoreError(f"{key!r} is not a store key (64 hex digits)")
        return f"manifests/{key[:2]}/{key}.json"

    def _local_safe(self, rel: str, *, read: bool = False) -> str:
        """file:// remotes: the store's containment rule (no symlinked component, no '..').
        ``read``: a violation refuses the entry being read (CorruptEntry), not the transfer."""
        p = self._p(rel)
        if self.local:
            try:
                safepath.no_links(self.root, p, f"remote {self.name}")
            except safepath.UnsafePath as e:
                if read:
                    raise CorruptEntry("?" * 64, f"{rel} on the remote is reached through a symlink "
                                       "(never followed)") from None
                raise self.fail(str(e)) from None
        return p

    # -- checks ------------------------------------------------------------------------------
    def check(self, *, create: bool = False) -> None:
        """One round trip that proves the remote is usable (reachable, credentials, bucket);
        RemoteError in one line otherwise. ``create``: a file:// remote's directory may be new."""
        if self._checked:
            return
        try:
            if self.local:
                root = Path(self.root)
                if not root.is_dir() and not create:
                    raise self.fail(f"{self.root} does not exist (create the share's directory first)")
                if root.exists() and not root.is_dir():
                    raise self.fail(f"{self.root} is not a directory")
                if root.is_dir() and os.listdir(root) and not (root / MARKER).exists() \
                        and not (root / "manifests").is_dir():
                    raise self.fail(f"{self.root} is not empty and not a Motorlab store")
            elif self.scheme == "s3":
                bucket = self.root.split("/")[0]
                try:
                    self.fs.call_s3("head_bucket", Bucket=bucket)
                except FileNotFoundError:
                    raise self.fail(f"bucket {bucket!r} does not exist (create it first)") from None
            else:
                bucket = self.root.split("/")[0]
                if not self.fs.exists(bucket):
                    raise self.fail(f"bucket {bucket!r} does not exist (create it first)")
        except RemoteError:
            raise
        except Exception as e:
            raise self.fail(e) from None
        self._checked = True

    def _call(self, fn, *a, **k):
        try:
            return fn(*a, **k)
        except (FileNotFoundError, FileExistsError, RemoteError, CorruptEntry):
            raise
        except (NotAFile, IsADirectoryError, NotADirectoryError) as e:
            where = str(e.filename or (a[0] if a else "?"))
            base = self._p("")
            rel = where[len(base):] if where.startswith(base) else where
            raise CorruptEntry("?" * 64, f"{rel.lstrip('/')} on the remote is not a regular file") from None
        except Exception as e:
            if _is_exists(e):
                raise FileExistsError(str(e)) from None
            raise self.fail(e) from None

    # -- reading -----------------------------------------------------------------------------
    def _cat(self, rel: str, limit: int) -> bytes | None:
        """At most ``limit + 1`` bytes of a remote file (None if absent)."""
        p = self._local_safe(rel, read=True)
        try:
            return self._call(self.fs.cat_file, p, start=0, end=limit + 1)
        except FileNotFoundError:
            return None

    def manifest(self, key: str) -> tuple[dict, bytes] | None:
        """(manifest, bytes) of ``key`` on the remote, checked; None if absent. CorruptEntry if bad."""
        try:
            raw = self._cat(self.man_rel(key), MAX_MANIFEST)
        except CorruptEntry as e:
            raise CorruptEntry(key, e.reason) from None
        if raw is None:
            return None
        if len(raw) > MAX_MANIFEST:
            raise CorruptEntry(key, f"remote manifest has over {MAX_MANIFEST} bytes")
        return manifest_schema.parse(key, raw, "remote manifest"), bytes(raw)

    def has_manifests(self, keys: Iterable[str]) -> set[str]:
        keys = list(keys)
        return {k for k, rel in zip(keys, self._present([self.man_rel(k) for k in keys]))
                if rel is not None}

    def _present(self, rels: list[str]) -> list[dict | None]:
        """Per relative path: its info dict (``size``, maybe ``ETag``) if the remote has it."""
        if not rels:
            return []
        if len(rels) > LIST_OVER:
            found: dict[str, dict] = {}
            for top in sorted({r.split("/")[0] for r in rels}):
                try:
                    listing = self._call(self.fs.find, self._p(top), detail=True)
                except FileNotFoundError:
                    listing = {}
                base = self._p("")
                for path, info in listing.items():
                    rel = path[len(base):] if path.startswith(base) else path[len(base.lstrip("/")):]
                    found[rel.lstrip("/")] = info
            return [found.get(r) for r in rels]

        def one(rel: str) -> dict | None:
            try:
                if self.scheme == "s3":   # one HEAD (fs.info would also LIST for a missing file)
                    bucket, _, key = self._p(rel).partition("/")
                    r = self._call(self.fs.call_s3, "head_object", Bucket=bucket, Key=key)
                    return {"size": r.get("ContentLength"), "ETag": r.get("ETag")}
                return self._call(self.fs.info, self._local_safe(rel))
            except FileNotFoundError:
                return None
        with cf.ThreadPoolExecutor(min(self.workers, len(rels))) as pool:
            return list(pool.map(one, rels))

    def fetch_object(self, digest: str, size: int, dst: Path) -> None:
        """Copy the remote object to ``dst`` (a fresh local temp path), at most ``size`` bytes,
        and check its sha256; CorruptEntry if it is missing, too long, short or altered."""
        rel = self.obj_rel(digest)
        p = self._local_safe(rel, read=True)
        h = hashlib.sha256()
        n = 0
        fd = os.open(dst, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o644)
        try:
            def write(b: bytes) -> None:
                nonlocal n
                n += len(b)
                if n > size:
                    raise CorruptEntry("?" * 64, f"remote object {digest[:12]} is longer than its manifest says")
                h.update(b)
                view = memoryview(b)
                while view:
                    view = view[os.write(fd, view):]
            try:
                if size <= SMALL:
                    write(self._call(self.fs.cat_file, p, start=0, end=size + 1))
                else:
                    with self._call(self.fs.open, p, "rb", block_size=8 * CHUNK) as f:
                        while True:
                            b = self._call(f.read, min(CHUNK * 8, size + 1 - n))
                            if not b:
                                break
                            write(b)
            except FileNotFoundError:
                raise CorruptEntry("?" * 64, f"remote object {digest[:12]} is missing") from None
            os.fsync(fd)
        finally:
            os.close(fd)
        if n != size:
            raise CorruptEntry("?" * 64, f"remote object {digest[:12]} has {n} bytes, its manifest says {size}")
        if h.hexdigest() != digest:
            raise CorruptEntry("?" * 64, f"remote object {digest[:12]} does not match its digest")

    # -- writing -----------------------------------------------------------------------------
    def _tmp_rel(self, label: str) -> str:
        return f"tmp/{label[:24]}.{socket.gethostname()}.{os.getpid()}.{uuid.uuid4().hex[:12]}"

    def clean_tmp(self, max_age: float = 86400.0) -> int:
        """Remove what killed writers left in a ``file://`` remote's ``tmp/`` (their pid is dead
        on this host, or the file is older than ``max_age``); regular files only, never through
        a symlink. S3/GCS writes never go through ``tmp/``. Returns the count."""
        if not self.local:
            return 0
        d = self._local_safe("tmp")
        try:
            if not os.path.isdir(d) or os.path.islink(d):
                return 0
            names = os.listdir(d)
        except OSError:
            return 0
        host, n = socket.gethostname(), 0
        for name in names:
            parts = name.split(".")
            try:
                h, pid = ".".join(parts[1:-2]), int(parts[-2])
            except (ValueError, IndexError):
                h, pid = "", -1
            p = os.path.join(d, name)
            try:
                st = os.lstat(p)
                dead = (h == host and pid > 0 and pid != os.getpid() and not _pid_alive(pid)) \
                    or time.time() - st.st_mtime > max_age
                if dead and stat.S_ISREG(st.st_mode):
                    os.unlink(p)
                    n += 1
            except OSError:
                continue
        if n:
            log.warning("remote %s: removed %d leftover temp file(s) of interrupted pushes", self.name, n)
        return n

    def put_object(self, digest: str, src: Path) -> None:
        rel = self.obj_rel(digest)
        if self.local:
            tmp = self._local_safe(self._tmp_rel(digest[:16]))
            final = self._local_safe(rel)
            os.makedirs(os.path.dirname(tmp), exist_ok=True)
            os.makedirs(os.path.dirname(final), exist_ok=True)
            try:
                with open(src, "rb") as fi:
                    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o644)
                    try:
                        while b := fi.read(CHUNK):
                            view = memoryview(b)
                            while view:
                                view = view[os.write(fd, view):]
                        os.fsync(fd)
                    finally:
                        os.close(fd)
                os.replace(tmp, final)
            finally:
                if os.path.lexists(tmp):
                    os.unlink(tmp)
            return
        self._call(self.fs.put_file, str(src), self._p(rel))

    def put_manifest(self, key: str, data: bytes) -> bool:
        """Write ``key``'s manifest if the remote has none: True if ours is the one kept."""
        return self._put_once(self.man_rel(key), data)

    def _put_once(self, rel: str, data: bytes) -> bool:
        if self.local:
            tmp = self._local_safe(self._tmp_rel(rel.rsplit("/", 1)[-1]))
            final = self._local_safe(rel)
            os.makedirs(os.path.dirname(tmp), exist_ok=True)
            os.makedirs(os.path.dirname(final), exist_ok=True)
            try:
                fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o644)
                try:
                    os.write(fd, data)
                    os.fsync(fd)
                finally:
                    os.close(fd)
                try:
                    os.link(tmp, final)      # fails if another writer got there first
                except FileExistsError:
                    return False
                except OSError as e:
                    if e.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
                        raise
                    if os.path.lexists(final):   # a share without hard links: check, then rename
                        return False
                    os.replace(tmp, final)
                return True
            finally:
                if os.path.lexists(tmp):
                    os.unlink(tmp)
        if self.conditional:
            try:
                self._call(self.fs.pipe_file, self._p(rel), data, mode="create")
                return True
            except FileExistsError:
                return False
            except TypeError:          # this backend's pipe_file has no mode=: check, then put
                self.conditional = False
        if self._present([rel])[0] is not None:
            return False
        self._call(self.fs.pipe_file, self._p(rel), data)
        return True

    def _put_over(self, rel: str, data: bytes) -> None:
        """Overwrite a file (a manifest known to be bad there): temp + rename on file://."""
        if self.local:
            final = self._local_safe(rel)
            tmp = self._local_safe(self._tmp_rel("replace"))
            os.makedirs(os.path.dirname(tmp), exist_ok=True)
            with open(tmp, "xb") as f:
                f.write(data)
                os.fsync(f.fileno())
            os.replace(tmp, final)
            return
        self._call(self.fs.pipe_file, self._p(rel), data)

    def write_marker(self) -> None:
        if self._present([MARKER])[0] is None:
            try:
                self._put_once(MARKER, json.dumps(STORE_FORMAT).encode())
            except FileExistsError:
                pass

    def put_record(self, rel: str, data: bytes) -> None:
        """A job record (``sweeps/<sweep>/<job>.json``): plain overwrite (records are not entries)."""
        if self.local:
            final = self._local_safe(rel)
            tmp = self._local_safe(self._tmp_rel("record"))
            os.makedirs(os.path.dirname(tmp), exist_ok=True)
            os.makedirs(os.path.dirname(final), exist_ok=True)
            with open(tmp, "wb") as f:
                f.write(data)
            os.replace(tmp, final)
            return
        self._call(self.fs.pipe_file, self._p(rel), data)

    def records(self, sweep_id: str) -> dict[str, bytes]:
        """{file name: bytes} of ``sweeps/<sweep_id>/*.json`` (bounded reads)."""
        safepath.check_name(sweep_id, "sweep id")
        try:
            paths = self._call(self.fs.ls, self._local_safe(f"sweeps/{sweep_id}"), detail=False)
        except FileNotFoundError:
            return {}
        out = {}
        for p in paths:
            n = str(p).rsplit("/", 1)[-1]
            if re.match(r"^[0-9]{1,9}\.json\Z", n):
                raw = self._cat(f"sweeps/{sweep_id}/{n}", MAX_RECORD)
                if raw is not None and len(raw) <= MAX_RECORD:
                    out[n] = bytes(raw)
        return out

    # -- transfers ---------------------------------------------------------------------------
    def _pool(self, n: int) -> cf.ThreadPoolExecutor:
        return cf.ThreadPoolExecutor(max(1, min(self.workers, n)))


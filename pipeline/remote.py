"""A remote store in object storage (issue 17): ``s3://bucket/prefix``, ``gs://bucket/prefix`` or
``file:///path`` (a mounted share) — s3fs / gcsfs (fsspec) or, for ``file://``, the few fsspec
calls done with plain file operations — with one code path and the store's own layout::

    <remote>/motorlab-store.json       the store marker
    <remote>/objects/ab/<sha256>       immutable, content-addressed blobs
    <remote>/manifests/ab/<key>.json   one per entry, written after its objects (presence = commit)
    <remote>/sweeps/<sweep>/<job>.json job records of sweeps whose jobs push (one table, item 4)
    <remote>/tmp/                      in-flight writes of ``file://`` remotes (temp name + rename)

What is trusted: nothing the remote returns is used before it is checked. A manifest is read
with a size bound (``MAX_MANIFEST``) and checked like a local one (``Store.check_manifest``);
every object is streamed into the local store's ``tmp/`` with its size capped at what the
manifest says and its sha256 compared before it is moved to its content address; manifests are
linked last. An entry with a bad object is refused (the rest of the pull goes on) and the run
recomputes it. What is not: a writer with bucket access can forge a *consistent* entry (new
objects, new manifest); digests detect corruption, not forgery. Signed packs (``export --sign``)
remain the answer for carriers that are not trusted.

Writes. Objects first, manifests last, so a partial transfer (a killed push) leaves no entry
half-visible on the remote; on S3 a PUT is atomic (an object appears only when complete, an
interrupted multipart upload never appears). On ``file://`` every file is written under
``tmp/`` and renamed into place. First complete writer wins: manifests are written with
``If-None-Match: *`` on S3 (s3fs ``mode="create"``), with ``os.link`` on ``file://``. Where the
backend has no conditional write (an S3-compatible server that ignores the header, gcsfs
without ``mode=``) the fallback is check-then-put: two writers racing inside that window both
write a complete, valid manifest of the same key and the last one stays — their outputs are
content-addressed, so a deterministic stage's entries are identical apart from metadata.

Credentials are never stored by Motorlab: each backend reads its standard environment and
config files (``AWS_ACCESS_KEY_ID``/``AWS_PROFILE``/``~/.aws``, ``AWS_ENDPOINT_URL`` for an
S3-compatible server, ``GOOGLE_APPLICATION_CREDENTIALS``). Connect and read timeouts are bounded
(``MOTORLAB_REMOTE_TIMEOUT``, default 5 s to connect) so an unreachable endpoint fails in one line.

Remotes are named in the project: ``motorlab remote add NAME URL`` writes ``.motorlab/config``
beside the project's ``pyproject.toml`` (or in the working directory when there is no project),
so ``pyproject.toml`` itself is never rewritten.
"""
from __future__ import annotations

import concurrent.futures as cf
import errno
import hashlib
import json
import logging
import os
import re
import socket
import tomllib
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from motorlab.pipeline import safepath
from motorlab.pipeline.store import HEX64, MARKER, MAX_MANIFEST, MAX_RECORD, STORE_FORMAT, CorruptEntry, Store, StoreError

log = logging.getLogger("motorlab.remote")

SCHEMES = {"s3": ("s3fs", "s3"), "gs": ("gcsfs", "gcs"), "file": (None, None)}
CONFIG_DIR, CONFIG_FILE = ".motorlab", "config"
CHUNK = 1 << 20
SMALL = 16 << 20          # objects up to this size are fetched with one ranged GET
LIST_OVER = 64            # more files than this to check on a remote: one listing instead of HEADs
WORKERS_ENV, TIMEOUT_ENV = "MOTORLAB_REMOTE_WORKERS", "MOTORLAB_REMOTE_TIMEOUT"


class RemoteError(StoreError):
    """A remote cannot be used (bad URL, unreachable, no credentials, no bucket); one line."""


# -- configuration ---------------------------------------------------------------------------
def config_path(start: Path | None = None) -> Path:
    """``.motorlab/config`` beside the project's pyproject.toml, else in the working directory."""
    from motorlab.pipeline.project import find_project

    project = find_project(start)
    base = project.root if project is not None else (start or Path.cwd()).absolute()
    return base / CONFIG_DIR / CONFIG_FILE


def read_config(start: Path | None = None) -> dict[str, Any]:
    """{"default": NAME | None, "remotes": {NAME: URL}} from ``.motorlab/config``."""
    remotes: dict[str, str] = {}
    default = None
    p = config_path(start)
    if p.is_file():
        try:
            raw = p.read_bytes()
            if len(raw) > MAX_RECORD:
                raise RemoteError(f"{p}: over {MAX_RECORD} bytes; not a Motorlab config")
            data = tomllib.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
            raise RemoteError(f"{p}: cannot read it as TOML ({e})") from None
        table = data.get("remotes", {})
        if not isinstance(table, dict):
            raise RemoteError(f"{p}: [remotes] must be a table of NAME = {{url = \"...\"}}")
        for name, v in table.items():
            url = v.get("url") if isinstance(v, dict) else v
            if not isinstance(url, str):
                raise RemoteError(f"{p}: remote {name!r} has no url")
            remotes[name] = url
        if isinstance(data.get("default"), str):
            default = data["default"]
        elif default is None:
            default = next(iter(table), None)
    if default not in remotes:
        default = next(iter(remotes), None)
    return {"default": default, "remotes": remotes}


def _toml_str(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)   # a JSON string is a TOML basic string


def write_config(cfg: dict[str, Any], start: Path | None = None) -> Path:
    """Write ``.motorlab/config`` atomically (temp file + rename). Holds names and URLs only."""
    p = config_path(start)
    lines = ["# Motorlab remotes (motorlab remote add/list/remove). No credentials here: each",
             "# backend reads its own environment and config files (AWS_*, ~/.aws, gcloud).", ""]
    if cfg.get("default"):
        lines.append(f"default = {_toml_str(cfg['default'])}")
        lines.append("")
    for name, url in cfg["remotes"].items():
        lines += [f"[remotes.{name}]", f"url = {_toml_str(url)}", ""]
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}")
    try:
        tmp.write_text("\n".join(lines), encoding="utf-8")
        os.replace(tmp, p)
    finally:
        if tmp.exists():
            tmp.unlink()
    return p


def file_remotes(start: Path | None = None) -> dict[str, str]:
    """The remotes of ``.motorlab/config`` only (what ``remote remove`` can remove)."""
    p = config_path(start)
    if not p.is_file():
        return {}
    data = tomllib.loads(p.read_text(encoding="utf-8"))
    return {n: (v.get("url") if isinstance(v, dict) else v) for n, v in data.get("remotes", {}).items()}


def add_remote(name: str, url: str, *, default: bool = False, start: Path | None = None) -> Path:
    safepath.check_name(name, "remote name")
    parse_url(name, url)   # refuse a bad URL before anything is written
    cfg = read_config(start)
    mine = file_remotes(start)
    if name in cfg["remotes"] and name in mine:
        raise RemoteError(f"remote {name} already exists ({cfg['remotes'][name]}); "
                          f"`motorlab remote remove {name}` first")
    mine[name] = url
    p = config_path(start)
    dflt = None
    if p.is_file():
        d = tomllib.loads(p.read_text(encoding="utf-8")).get("default")
        dflt = d if isinstance(d, str) else None
    if default or not (dflt or cfg["default"]):
        dflt = name
    return write_config({"default": dflt, "remotes": mine}, start)


def remove_remote(name: str, start: Path | None = None) -> Path:
    mine = file_remotes(start)
    if name not in mine:
        raise RemoteError(f"no remote named {name!r} in {config_path(start)} "
                          f"(remotes: {', '.join(read_config(start)['remotes']) or 'none'})")
    del mine[name]
    p = config_path(start)
    d = tomllib.loads(p.read_text(encoding="utf-8")).get("default")
    dflt = d if isinstance(d, str) and d in mine else next(iter(mine), None)
    return write_config({"default": dflt, "remotes": mine}, start)


def resolve(name: str | None, url: str | None = None, start: Path | None = None) -> "Remote":
    """The Remote named ``name`` (None: the default), or one for ``url`` if given."""
    if url:
        return Remote(name or "url", url)
    cfg = read_config(start)
    if name is None:
        name = cfg["default"]
        if name is None:
            raise RemoteError("no remote configured; add one with `motorlab remote add NAME URL` "
                              "(s3://bucket/prefix, gs://bucket/prefix or file:///path)")
    if name not in cfg["remotes"]:
        raise RemoteError(f"no remote named {name!r} (remotes: {', '.join(cfg['remotes']) or 'none'}; "
                          "`motorlab remote add NAME URL`)")
    return Remote(name, cfg["remotes"][name])


# -- URLs and filesystems ------------------------------------------------------------------------
def parse_url(name: str, url: str) -> tuple[str, str]:
    """(scheme, root path as fsspec wants it). RemoteError naming the remote if it is not allowed."""
    m = re.match(r"^([A-Za-z][A-Za-z0-9+.-]*)://(.*)$", url or "")
    allowed = "s3://bucket/prefix, gs://bucket/prefix or file:///absolute/path"
    if not m:
        raise RemoteError(f"remote {name}: {url!r} is not a URL (allowed: {allowed})")
    scheme, rest = m.group(1).lower(), m.group(2)
    if scheme not in SCHEMES:
        raise RemoteError(f"remote {name}: unknown scheme {scheme + '://'!r} in {url!r} (allowed: {allowed})")
    parts = [p for p in rest.split("/") if p]
    if any(p in (".", "..") for p in parts) or "\0" in rest or "\\" in rest:
        raise RemoteError(f"remote {name}: {url!r} has '.', '..' or a backslash in its path")
    if scheme == "file":
        if not rest.startswith("/"):
            raise RemoteError(f"remote {name}: {url!r} must name an absolute path (file:///path)")
        return scheme, "/" + "/".join(parts)
    if not parts or not re.match(r"^[a-z0-9][a-z0-9.\-_]{1,62}$", parts[0]):
        raise RemoteError(f"remote {name}: {url!r} has no valid bucket name (s3://bucket/prefix)")
    return scheme, "/".join(parts)


def _timeout() -> float:
    try:
        return max(0.5, float(os.environ.get(TIMEOUT_ENV, "5")))
    except ValueError:
        raise RemoteError(f"${TIMEOUT_ENV} must be a number of seconds, got {os.environ[TIMEOUT_ENV]!r}") from None


def _filesystem(name: str, scheme: str):
    mod, extra = SCHEMES[scheme]
    t = _timeout()
    if scheme == "file":
        return _LocalFS()
    try:
        __import__(mod)
    except ImportError:
        raise RemoteError(f"remote {name}: {scheme}:// needs {mod}: pip install 'motorlab[{extra}]'") from None
    if scheme == "s3":
        import s3fs

        kw: dict[str, Any] = {}
        endpoint = os.environ.get("AWS_ENDPOINT_URL_S3") or os.environ.get("AWS_ENDPOINT_URL")
        if endpoint:
            kw["endpoint_url"] = endpoint
        fs = s3fs.S3FileSystem(
            skip_instance_cache=True, use_listings_cache=False,
            config_kwargs={"connect_timeout": t, "read_timeout": max(30.0, 6 * t),
                           "retries": {"max_attempts": 2, "mode": "standard"}}, **kw)
        fs.retries = 2
        return fs
    import gcsfs

    return gcsfs.GCSFileSystem(requests_timeout=max(30.0, 6 * t), skip_instance_cache=True)


class _LocalFS:
    """The few fsspec calls Remote makes, for ``file://`` (no dependency; never follows a
    final symlink when reading)."""

    @staticmethod
    def cat_file(path: str, start: int = 0, end: int | None = None) -> bytes:
        from motorlab.pipeline.store import _read_nofollow

        return bytes(_read_nofollow(Path(path), (end or MAX_MANIFEST) - start)[0])

    @staticmethod
    def info(path: str) -> dict:
        st = os.lstat(path)
        return {"size": st.st_size, "type": "directory" if os.path.isdir(path) else "file"}

    @staticmethod
    def find(path: str, detail: bool = False):
        out = {}
        for d, _dirs, files in os.walk(path, followlinks=False):
            for f in files:
                p = os.path.join(d, f)
                out[p] = {"size": os.lstat(p).st_size}
        return out if detail else sorted(out)

    @staticmethod
    def ls(path: str, detail: bool = False):
        if not os.path.isdir(path):
            raise FileNotFoundError(path)
        return sorted(os.path.join(path, n) for n in os.listdir(path))

    @staticmethod
    def open(path: str, mode: str = "rb", block_size: int | None = None):
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        return os.fdopen(fd, mode)


def _explain(e: BaseException, remote: "Remote") -> str:
    """One line for a backend error."""
    names = {c.__name__ for c in type(e).__mro__}
    text = (str(e).strip().splitlines() or [type(e).__name__])[0][:300]
    if names & {"NoCredentialsError", "PartialCredentialsError", "CredentialRetrievalError",
                "DefaultCredentialsError", "RefreshError"}:
        return ("no credentials (the backend found none: set AWS_ACCESS_KEY_ID and "
                "AWS_SECRET_ACCESS_KEY or AWS_PROFILE for s3://, GOOGLE_APPLICATION_CREDENTIALS for gs://)")
    if names & {"EndpointConnectionError", "ConnectTimeoutError", "ConnectionError", "ClientConnectorError",
                "ServerTimeoutError", "ConnectionRefusedError", "TimeoutError", "ReadTimeoutError",
                "FSTimeoutError", "ClientOSError", "ProxyConnectionError"}:
        where = getattr(remote._fs, "endpoint_url", None) or os.environ.get("AWS_ENDPOINT_URL") or "its endpoint"
        return f"cannot reach {where} ({text})"
    if isinstance(e, PermissionError):
        return f"access denied ({text}; check the credentials' permissions)"
    return f"{type(e).__name__}: {text}"


def _is_exists(e: BaseException) -> bool:
    return isinstance(e, FileExistsError) or (
        isinstance(e, OSError) and e.errno == errno.EINVAL and "recondition" in str(e))


@dataclass
class Result:
    """What a push or pull did."""
    entries: int = 0                                    # entries in the closure
    transferred: list[str] = field(default_factory=list)   # entries added to the other side
    skipped: int = 0                                    # already there
    objects: int = 0                                    # objects moved
    bytes: int = 0
    refused: dict[str, str] = field(default_factory=dict)  # key -> why (a bad entry on the remote)
    missing: list[str] = field(default_factory=list)    # keys the source side does not hold


class Remote:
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
        return f"Remote({self.name}, {self.url})"

    def fail(self, e: BaseException | str) -> RemoteError:
        msg = e if isinstance(e, str) else _explain(e, self)
        return RemoteError(f"remote {self.name} ({self.url}): {msg}")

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

    def _local_safe(self, rel: str) -> str:
        """file:// remotes: the store's containment rule (no symlinked component, no '..')."""
        p = self._p(rel)
        if self.local:
            try:
                safepath.no_links(self.root, p, f"remote {self.name}")
            except safepath.UnsafePath as e:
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
        except Exception as e:
            if _is_exists(e):
                raise FileExistsError(str(e)) from None
            raise self.fail(e) from None

    # -- reading -----------------------------------------------------------------------------
    def _cat(self, rel: str, limit: int) -> bytes | None:
        """At most ``limit + 1`` bytes of a remote file (None if absent)."""
        p = self._local_safe(rel)
        try:
            return self._call(self.fs.cat_file, p, start=0, end=limit + 1)
        except FileNotFoundError:
            return None

    def manifest(self, key: str) -> tuple[dict, bytes] | None:
        """(manifest, bytes) of ``key`` on the remote, checked; None if absent. CorruptEntry if bad."""
        raw = self._cat(self.man_rel(key), MAX_MANIFEST)
        if raw is None:
            return None
        if len(raw) > MAX_MANIFEST:
            raise CorruptEntry(key, f"remote manifest has over {MAX_MANIFEST} bytes")
        try:
            m = json.loads(raw)
        except (ValueError, UnicodeDecodeError):
            raise CorruptEntry(key, "remote manifest is not valid JSON") from None
        Store.check_manifest(key, m)
        return m, bytes(raw)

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
        p = self._local_safe(rel)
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
            if re.match(r"^[0-9]{1,9}\.json$", n):
                raw = self._cat(f"sweeps/{sweep_id}/{n}", MAX_RECORD)
                if raw is not None and len(raw) <= MAX_RECORD:
                    out[n] = bytes(raw)
        return out

    # -- transfers ---------------------------------------------------------------------------
    def _pool(self, n: int) -> cf.ThreadPoolExecutor:
        return cf.ThreadPoolExecutor(max(1, min(self.workers, n)))

    def push(self, store: Store, keys: Iterable[str]) -> Result:
        """Send the entries ``keys`` (and their chunk entries) that the remote lacks: local
        entries are checked first (a bad one is not sent), objects go up in parallel, then the
        manifests (chunk entries before the entries listing them), each only after its objects."""
        from motorlab.pipeline.pack import closure

        self.check(create=True)
        res = Result()
        keys = closure(store, keys)
        res.entries = len(keys)
        have = self.has_manifests(keys)
        replace = have & self.bad_keys      # known bad there: ours replaces it
        have -= replace
        todo: list[str] = []
        mans: dict[str, dict] = {}
        for k in keys:
            if k in have:
                res.skipped += 1
                continue
            try:
                store.check(k, full=False)
            except (CorruptEntry, KeyError) as e:
                res.refused[k] = getattr(e, "reason", "missing")
                log.warning("not pushing %s: the local entry is bad (%s)", k[:12], res.refused[k])
                continue
            todo.append(k)
            mans[k] = store.manifest(k) or {}
        if not todo:
            return res
        self.write_marker()
        objs: dict[str, int] = {}
        for k in todo:
            for o in mans[k]["outputs"]:
                objs[o["digest"]] = o["size"]
        digests = sorted(objs)
        infos = self._present([self.obj_rel(d) for d in digests])
        send = [d for d, info in zip(digests, infos) if not self._same(d, objs[d], info, store)]
        failed: set[str] = set()

        def up(d: str) -> None:
            self.put_object(d, store.object_path(d))

        with self._pool(len(send)) as pool:
            futs = {pool.submit(up, d): d for d in send}
            for f in cf.as_completed(futs):
                d = futs[f]
                try:
                    f.result()
                    res.objects += 1
                    res.bytes += objs[d]
                except RemoteError:
                    for g in futs:
                        g.cancel()
                    raise
                except OSError as e:
                    failed.add(d)
                    log.warning("could not push object %s: %s", d[:12], e)
        chunks = {c for k in todo for c in mans[k].get("chunks", [])}
        order = [k for k in todo if k in chunks] + [k for k in todo if k not in chunks]
        ok = [k for k in order if not any(o["digest"] in failed for o in mans[k]["outputs"])]
        for level in ([k for k in ok if k in chunks], [k for k in ok if k not in chunks]):
            with self._pool(len(level)) as pool:
                def put(k: str) -> bool:
                    data = store.read_manifest_bytes(k)
                    if k in replace:
                        self._put_over(self.man_rel(k), data)
                        self.bad_keys.discard(k)
                        return True
                    return self.put_manifest(k, data)
                for k, added in zip(level, pool.map(put, level)):
                    if added:
                        res.transferred.append(k)
                    else:
                        res.skipped += 1
        return res

    @staticmethod
    def _same(digest: str, size: int, info: dict | None, store: Store) -> bool:
        """Does the remote hold this object already? Size must match; where S3 reports the MD5
        of a single-part upload (its ETag), that must match too (a rewritten object is resent)."""
        if info is None or info.get("size") != size:
            return False
        etag = str(info.get("ETag") or info.get("etag") or "").strip('"')
        if re.fullmatch(r"[0-9a-f]{32}", etag):
            h = hashlib.md5(usedforsecurity=False)
            with store.open_object(digest) as f:
                while b := f.read(CHUNK * 4):
                    h.update(b)
            return h.hexdigest() == etag
        return True

    def pull(self, store: Store, keys: Iterable[str]) -> Result:
        """Fetch the entries ``keys`` (and their chunk entries) the local store lacks. Every
        object is size-capped and digest-checked before it moves into place; manifests are
        linked last. A remote entry that fails a check is refused (named in ``refused``) and
        nothing of it becomes visible; the other entries are unaffected."""
        res = Result()
        keys = list(dict.fromkeys(keys))
        need: list[str] = []
        seen: set[str] = set()
        todo = keys
        local_ok: list[str] = []
        while todo:      # local closure first: a cached pull touches nothing remote
            nxt = []
            for k in todo:
                if k in seen:
                    continue
                seen.add(k)
                try:
                    if store.has(k):
                        local_ok.append(k)
                        nxt.extend((store.manifest(k) or {}).get("chunks", []))
                        continue
                except CorruptEntry as e:
                    if store.writable:
                        store.quarantine(k, e.reason)
                need.append(k)
            todo = nxt
        res.skipped = len(local_ok)
        if not need:
            res.entries = len(local_ok)
            return res
        self.check()
        try:
            store.require("pull", create=True)
        except StoreError as e:
            raise RemoteError(f"pull from remote {self.name}: {e}") from None
        if not store.writable:
            raise RemoteError(f"pull from remote {self.name}: {store.why_not_writable}")
        got: dict[str, tuple[dict, bytes]] = {}
        level = need
        while level:
            def one(k: str):
                try:
                    return k, self.manifest(k), None
                except CorruptEntry as e:
                    return k, None, e.reason
            nxt = []
            with self._pool(len(level)) as pool:
                for k, m, why in pool.map(one, level):
                    if why:
                        res.refused[k] = why
                    elif m is None:
                        res.missing.append(k)
                    else:
                        got[k] = m
                        for c in m[0].get("chunks", []):
                            if c not in seen:
                                seen.add(c)
                                try:
                                    if store.has(c):
                                        res.skipped += 1
                                        continue
                                except CorruptEntry:
                                    pass
                                nxt.append(c)
            level = nxt
        res.entries = len(local_ok) + len(got) + len(res.refused)
        if not got:
            return res
        staging = store.stage_dir("pull")
        try:
            objs: dict[str, int] = {}
            for k, (m, _) in got.items():
                for o in m["outputs"]:
                    if not store.has_object(o["digest"], o["size"]):
                        objs[o["digest"]] = o["size"]
            bad: dict[str, str] = {}

            def down(d: str) -> None:
                self.fetch_object(d, objs[d], staging / d)

            with self._pool(len(objs)) as pool:
                futs = {pool.submit(down, d): d for d in objs}
                for f in cf.as_completed(futs):
                    d = futs[f]
                    try:
                        f.result()
                    except CorruptEntry as e:
                        bad[d] = e.reason
                    except RemoteError:
                        for g in futs:
                            g.cancel()
                        raise
            for d in objs:       # verified: objects first (atomic renames) ...
                if d not in bad:
                    store.place_object(d, staging / d)
                    res.objects += 1
                    res.bytes += objs[d]
            chunks = {c for m, _ in got.values() for c in m.get("chunks", [])}
            for k in sorted(got, key=lambda k: k not in chunks):   # ... manifests last
                m, raw = got[k]
                why = next((bad[o["digest"]] for o in m["outputs"] if o["digest"] in bad), None)
                if why:
                    res.refused[k] = why
                    self.bad_keys.add(k)
                    log.warning("remote %s: entry %s (stage %s) refused: %s", self.name, k[:12],
                                m.get("stage", "?"), why)
                    continue
                staged = staging / f"{k}.json"
                with open(staged, "xb") as f:
                    f.write(raw)
                    f.flush()
                    os.fsync(f.fileno())
                if store.link_manifest(k, staged):
                    store.update_index(m)
                    res.transferred.append(k)
                else:
                    res.skipped += 1
        finally:
            import shutil

            shutil.rmtree(staging, ignore_errors=True)
        return res

    def verify(self) -> tuple[int, list[str]]:
        """Check every entry on the remote (manifest, objects: size and sha256): (n, problems)."""
        problems: list[str] = []
        try:
            listing = self._call(self.fs.find, self._p("manifests"))
        except FileNotFoundError:
            listing = []
        keys = sorted({str(p).rsplit("/", 1)[-1][:-5] for p in listing
                       if str(p).endswith(".json") and HEX64.match(str(p).rsplit("/", 1)[-1][:-5])})
        import tempfile

        with tempfile.TemporaryDirectory() as td:
            def one(k: str) -> list[str]:
                try:
                    got = self.manifest(k)
                except CorruptEntry as e:
                    return [f"{k[:12]}: {e.reason}"]
                out = []
                for o in got[0]["outputs"] if got else []:
                    dst = Path(td) / uuid.uuid4().hex
                    try:
                        self.fetch_object(o["digest"], o["size"], dst)
                    except CorruptEntry as e:
                        out.append(f"{k[:12]}: {e.reason}")
                    finally:
                        if dst.exists():
                            dst.unlink()
                return out
            with self._pool(len(keys)) as pool:
                for p in pool.map(one, keys):
                    problems += p
        return len(keys), problems


# -- the run-cache (remote.pull / remote.push in the config) ----------------------------------
class RunCache:
    """What an Engine uses: look missing stages up on the remote, send commits to it."""

    def __init__(self, remote: Remote, pull: bool, push: bool):
        self.remote, self.pull_on, self.push_on = remote, pull, push
        self.disabled: str | None = None

    def _guard(self, what: str, fn, *a):
        if self.disabled:
            return None
        try:
            return fn(*a)
        except RemoteError as e:   # the run goes on locally; said once
            self.disabled = str(e)
            log.error("%s; %s disabled for this run", e, what)
            return None

    def fetch(self, store: Store, keys: list[str]) -> list[str]:
        """Pull what the remote holds of ``keys``; returns the keys now in the local store."""
        if not self.pull_on or not keys:
            return []
        res = self._guard("remote.pull", self.remote.pull, store, keys)
        if res is None:
            return []
        for k, why in res.refused.items():
            log.warning("remote %s: entry %s refused (%s); it will be recomputed", self.remote.name, k[:12], why)
        return res.transferred

    def send(self, store: Store, keys: list[str]) -> None:
        if self.push_on and keys:
            res = self._guard("remote.push", self.remote.push, store, keys)
            if res is not None and res.transferred:
                log.info("pushed %d entr%s to remote %s", len(res.transferred),
                         "y" if len(res.transferred) == 1 else "ies", self.remote.name)

    def send_record(self, relpath: str, data: bytes) -> None:
        if self.push_on and relpath.startswith("sweeps/"):
            self._guard("remote.push", self.remote.put_record, relpath, data)


REMOTE_KEYS = ("name", "url", "pull", "push")


def check_block(block: Any) -> None:
    """The config's ``remote:`` block (schema check; ConfigError-like ValueError in one line)."""
    from motorlab.pipeline.schema import ConfigError

    if block is None:
        return
    if not isinstance(block, dict):
        raise ConfigError(f"remote: expected a mapping with keys {', '.join(REMOTE_KEYS)}, got {block!r}")
    unknown = sorted(set(block) - set(REMOTE_KEYS))
    if unknown:
        raise ConfigError(f"remote.{unknown[0]}: unknown key (allowed: {', '.join(REMOTE_KEYS)})")
    for k in ("pull", "push"):
        if not isinstance(block.get(k, False), bool):
            raise ConfigError(f"remote.{k}: expected true or false, got {block.get(k)!r}")
    for k in ("name", "url"):
        v = block.get(k)
        if v is not None and not (isinstance(v, str) and v):
            raise ConfigError(f"remote.{k}: expected a string or null, got {v!r}")


def run_cache(plain: dict[str, Any]) -> RunCache | None:
    """The RunCache the config asks for (``remote.pull`` / ``remote.push``), else None."""
    block = plain.get("remote") or {}
    if not isinstance(block, dict) or not (block.get("pull") or block.get("push")):
        return None
    check_block(block)
    return RunCache(resolve(block.get("name"), block.get("url")), bool(block.get("pull")), bool(block.get("push")))


def attach(store: Store, plain: dict[str, Any]) -> Store:
    """Give ``store`` the run-cache of the config (``store.remote``; None when off)."""
    store.remote = run_cache(plain)
    return store

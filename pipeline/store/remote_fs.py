"""Remote stores on fsspec: URL schemes, filesystems (a local one for ``file://``), timeouts,
the errors a remote gives, in one line."""
from __future__ import annotations

import errno
import logging
import os
import re
import stat
from typing import Any

from motorlab.pipeline.store.store import (
    MAX_MANIFEST,
    StoreError,
)

log = logging.getLogger("motorlab.remote")

SCHEMES = {"s3": ("s3fs", "s3"), "gs": ("gcsfs", "gcs"), "file": (None, None)}
CONFIG_DIR, CONFIG_FILE = ".motorlab", "config"
CHUNK = 1 << 20
SMALL = 16 << 20          # objects up to this size are fetched with one ranged GET
LIST_OVER = 64            # more files than this to check on a remote: one listing instead of HEADs
WORKERS_ENV, TIMEOUT_ENV = "MOTORLAB_REMOTE_WORKERS", "MOTORLAB_REMOTE_TIMEOUT"


class RemoteError(StoreError):
    """A remote cannot be used (bad URL, unreachable, no credentials, no bucket); one line."""




# -- URLs and filesystems ------------------------------------------------------------------------
#: a remote's name: it is a TOML key in ``.motorlab/config`` and a word on the command line
REMOTE_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_-]{0,63}\Z")
REMOTE_NAME_RULE = "letters, digits, '_' and '-', not starting with '-', at most 64 characters"
CREDENTIALS_HELP = ("credentials never go in a URL: each backend reads its own environment "
                    "(AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY or AWS_PROFILE for s3://, "
                    "GOOGLE_APPLICATION_CREDENTIALS for gs://)")
_USERINFO = re.compile(r"(?i)(^[a-z][a-z0-9+.-]*://)[^/?#]*@")
_QUERY = re.compile(r"[?#].*", re.S)


def redact(text: object) -> str:
    """``text`` with every URL's user-info (``KEY:SECRET@``) and query string / fragment
    replaced by ``***`` — what messages and logs show of a URL."""
    t = str(text)
    t = re.sub(r"(?i)\b([a-z][a-z0-9+.-]*://)[^/\s'\"?#]*@", r"\1***@", t)
    return re.sub(r"(?i)(\b[a-z][a-z0-9+.-]*://[^\s'\"?#]*)[?#][^\s'\"]*", r"\1?***", t)


def check_remote_name(name: object) -> str:
    if not isinstance(name, str) or not REMOTE_NAME.match(name):
        raise RemoteError(f"remote name {redact(repr(name))[:80]} is not a plain name (allowed: {REMOTE_NAME_RULE})")
    return name


def parse_url(name: str, url: str) -> tuple[str, str]:
    """(scheme, root path as fsspec wants it). RemoteError naming the remote if it is not
    allowed; a URL carrying credentials (``KEY:SECRET@`` or a query string) is refused and never
    shown unredacted."""
    shown = redact(repr(url))
    if not isinstance(url, str):
        raise RemoteError(f"remote {name}: {shown} is not a URL")
    m = re.match(r"^([A-Za-z][A-Za-z0-9+.-]*)://(.*)\Z", url or "")
    allowed = "s3://bucket/prefix, gs://bucket/prefix or file:///absolute/path"
    if not m:
        raise RemoteError(f"remote {name}: {shown} is not a URL (allowed: {allowed})")
    if _USERINFO.match(url) or _QUERY.search(m.group(2)):
        raise RemoteError(f"remote {name}: {shown} carries credentials or options in the URL; refused "
                          f"({CREDENTIALS_HELP}; AWS_ENDPOINT_URL for an S3-compatible server)")
    scheme, rest = m.group(1).lower(), m.group(2)
    if scheme not in SCHEMES:
        raise RemoteError(f"remote {name}: unknown scheme {scheme + '://'!r} in {shown} (allowed: {allowed})")
    parts = [p for p in rest.split("/") if p]
    if any(p in (".", "..") for p in parts) or "\0" in rest or "\\" in rest:
        raise RemoteError(f"remote {name}: {shown} has '.', '..' or a backslash in its path")
    if scheme == "file":
        if not rest.startswith("/"):
            raise RemoteError(f"remote {name}: {shown} must name an absolute path (file:///path)")
        return scheme, "/" + "/".join(parts)
    if not parts or not re.match(r"^[a-z0-9][a-z0-9.\-_]{1,62}\Z", parts[0]):
        raise RemoteError(f"remote {name}: {shown} has no valid bucket name (s3://bucket/prefix)")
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
    assert mod is not None    # only file:// has no backend module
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


class NotAFile(OSError):
    """A remote path is a FIFO, device, directory or symlink: the entry is refused, nothing blocks."""


class _LocalFS:
    """The few fsspec calls Remote makes, for ``file://`` (no dependency). Reads never follow a
    final symlink and never block: files are opened ``O_NONBLOCK | O_NOFOLLOW`` and must be
    regular files (a FIFO, device, directory or symlink raises :class:`NotAFile`)."""

    @staticmethod
    def _open_regular(path: str) -> int:
        flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
        try:
            fd = os.open(path, flags)
        except OSError as e:
            if e.errno in (errno.ELOOP, errno.EISDIR, errno.ENXIO, errno.EWOULDBLOCK):
                raise NotAFile(e.errno, "not a regular file", path) from None
            raise
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise NotAFile(errno.EINVAL, "not a regular file", path)
        return fd

    @classmethod
    def cat_file(cls, path: str, start: int = 0, end: int | None = None) -> bytes:
        fd = cls._open_regular(path)
        try:
            limit, chunks, n = (end or MAX_MANIFEST) - start, [], 0
            while n < limit:
                b = os.read(fd, min(CHUNK * 4, limit - n))
                if not b:
                    break
                chunks.append(b)
                n += len(b)
            return b"".join(chunks)
        finally:
            os.close(fd)

    @staticmethod
    def info(path: str) -> dict:
        st = os.lstat(path)
        kind = "directory" if stat.S_ISDIR(st.st_mode) else "file" if stat.S_ISREG(st.st_mode) else "other"
        return {"size": st.st_size, "type": kind}

    @staticmethod
    def find(path: str, detail: bool = False):
        out = {}
        for d, _dirs, files in os.walk(path, followlinks=False):
            for f in files:
                p = os.path.join(d, f)
                try:
                    st = os.lstat(p)
                except OSError:
                    continue
                out[p] = {"size": st.st_size, "type": "file" if stat.S_ISREG(st.st_mode) else "other"}
        return out if detail else sorted(out)

    @staticmethod
    def ls(path: str, detail: bool = False):
        if not os.path.isdir(path) or os.path.islink(path):
            raise FileNotFoundError(path)
        return sorted(os.path.join(path, n) for n in os.listdir(path))

    @classmethod
    def open(cls, path: str, mode: str = "rb", block_size: int | None = None):
        return os.fdopen(cls._open_regular(path), mode)


def _explain(e: BaseException, remote: Any) -> str:
    """One line for a backend error."""
    names = {c.__name__ for c in type(e).__mro__}
    text = redact((str(e).strip().splitlines() or [type(e).__name__])[0][:300])
    if names & {"NoCredentialsError", "PartialCredentialsError", "CredentialRetrievalError",
                "DefaultCredentialsError", "RefreshError"}:
        return ("no credentials (the backend found none: set AWS_ACCESS_KEY_ID and "
                "AWS_SECRET_ACCESS_KEY or AWS_PROFILE for s3://, GOOGLE_APPLICATION_CREDENTIALS for gs://)")
    if names & {"EndpointConnectionError", "ConnectTimeoutError", "ConnectionError", "ClientConnectorError",
                "ServerTimeoutError", "ConnectionRefusedError", "TimeoutError", "ReadTimeoutError",
                "FSTimeoutError", "ClientOSError", "ProxyConnectionError"}:
        where = getattr(remote._fs, "endpoint_url", None) or os.environ.get("AWS_ENDPOINT_URL") or "its endpoint"
        return f"cannot reach {redact(where)} ({text})"
    if isinstance(e, PermissionError):
        return f"access denied ({text}; check the credentials' permissions)"
    return f"{type(e).__name__}: {text}"


def _is_exists(e: BaseException) -> bool:
    return isinstance(e, FileExistsError) or (
        isinstance(e, OSError) and e.errno == errno.EINVAL and "recondition" in str(e))

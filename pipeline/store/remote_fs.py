"""Remote stores on fsspec: URL schemes, filesystems (a local one for ``file://``), timeouts,
the errors a remote gives, in one line."""
from __future__ import annotations

import errno
import logging
import os
import re
from pathlib import Path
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
        from motorlab.pipeline.store.store import _read_nofollow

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


def _explain(e: BaseException, remote: Any) -> str:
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

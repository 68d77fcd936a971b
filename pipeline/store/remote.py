"""A remote store in object storage: ``s3://bucket/prefix``, ``gs://bucket/prefix`` or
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
so ``pyproject.toml`` itself is never rewritten."""
from __future__ import annotations

import logging
from pathlib import Path

from motorlab.pipeline.store.remote_config import (  # noqa: F401 (part of this module's API)
    _toml_str,
    add_remote,
    config_path,
    file_remotes,
    read_config,
    remove_remote,
    write_config,
)
from motorlab.pipeline.store.remote_fs import (  # noqa: F401 (part of this module's API)
    CHUNK,
    CONFIG_DIR,
    CONFIG_FILE,
    LIST_OVER,
    SCHEMES,
    SMALL,
    TIMEOUT_ENV,
    WORKERS_ENV,
    NotAFile,
    RemoteError,
    _explain,
    _filesystem,
    _is_exists,
    _LocalFS,
    _timeout,
    parse_url,
    redact,
)
from motorlab.pipeline.store.sync import (
    Result,  # noqa: F401
    _Sync,
)

log = logging.getLogger("motorlab.remote")


class Remote(_Sync):
    """A remote store: its primitives (:mod:`~motorlab.pipeline.store.remote_base`) and push, pull
    and verify (:mod:`~motorlab.pipeline.store.sync`)."""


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

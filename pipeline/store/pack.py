"""Export / import of store entries (for CI caches and moving stores between machines).

A pack is a gzip'd tar: ``PACK.json`` first (every member's sha256 and size), optionally
``PACK.sig`` (an HMAC-SHA256 of ``PACK.json`` with the key in ``$MOTORLAB_PACK_KEY``), then the
manifests and the objects they reference.

Import is bounded and all or nothing:

* The pack is read as a stream. ``PACK.json`` is read first (at most 16 MiB); the sizes it lists
  must add up to at most the import limit (``--max-bytes``, ``$MOTORLAB_IMPORT_MAX_BYTES``,
  default 1 GiB) and each member's tar header must give exactly the size the index lists before
  a byte of it is read; the decompressed stream as a whole is capped at what the index allows. So
  neither memory nor disk use depends on what a hostile pack holds: manifests (small) are held in
  memory, objects are streamed to temporary files in the store's ``tmp/`` in 1 MiB pieces.
* Everything is checked — member names, sizes, digests, manifest schemas, that every referenced
  object is in the pack or the store, the signature if one is required — while the members are
  staged in ``tmp/``; nothing is visible yet. Only then do objects move into place and manifests
  are linked last (the store's commit order); a failure while linking removes the manifests this
  import added. A full disk while staging leaves the store as it was.

What a signature adds: digests catch corruption, not forgery — whoever can rewrite a pack can fix
its digests. With ``export --sign`` and ``import --require-signature`` a pack is accepted only if
it was written by someone holding the same key.
"""
from __future__ import annotations

import errno
import gzip
import hashlib
import hmac
import io
import json
import os
import re
import shutil
import stat
import tarfile
import time
import uuid
import zlib
from pathlib import Path
from typing import Any, Iterable, cast

from motorlab.pipeline.core import bounded, safepath
from motorlab.pipeline.store import manifest_schema, walk
from motorlab.pipeline.store import store as _store_mod
from motorlab.pipeline.store.store import HEX64, MAX_MANIFEST, CorruptEntry, Store, StoreError

PACK_SCHEMA = "motorlab.pack/1"
SIG_SCHEMA = "motorlab.packsig/1"
KEY_ENV = "MOTORLAB_PACK_KEY"
MAX_ENV = "MOTORLAB_IMPORT_MAX_BYTES"
DEFAULT_MAX_BYTES = 1 << 30
MAX_INDEX = 16 << 20
MIN_KEY = 16
MEMBER = re.compile(r"^(manifests/[0-9a-f]{2}/[0-9a-f]{64}\.json|objects/[0-9a-f]{2}/[0-9a-f]{64})\Z")
CHUNK = 1 << 20


class PackError(ValueError):
    """A pack is malformed, truncated, too big, unsigned or tampered with; nothing was imported."""


#: the largest extended header (GNU long name / long link, pax) a pack may carry: a store path
#: is under 100 bytes; tarfile would otherwise read whatever size the header claims into memory
MAX_HEADER = 64 << 10


class _BoundedTarInfo(tarfile.TarInfo):
    """A TarInfo whose extended headers are bounded like members are: a GNU long
    name / long link or pax header over :data:`MAX_HEADER` bytes, and any GNU sparse member,
    is refused before its data is read."""

    def _proc_member(self, tf):
        if self.type in (tarfile.GNUTYPE_LONGNAME, tarfile.GNUTYPE_LONGLINK, tarfile.XHDTYPE,
                         tarfile.XGLTYPE, tarfile.SOLARIS_XHDTYPE) and self.size > MAX_HEADER:
            kind = "pax" if self.type in (tarfile.XHDTYPE, tarfile.XGLTYPE, tarfile.SOLARIS_XHDTYPE) else "GNU long-name"
            raise PackError(f"pack has a {kind} header of {self.size} bytes (limit {MAX_HEADER}); "
                            "not a Motorlab pack")
        if self.type == tarfile.GNUTYPE_SPARSE:
            raise PackError(f"pack member {_show(self.name)} is a sparse file, not a regular file")
        return super()._proc_member(tf)


def _show(name: str) -> str:
    """A member name for a message: repr, at most 100 characters."""
    return repr(name[:100] + ("…" if len(name) > 100 else ""))


def pack_key(what: str) -> bytes:
    """The HMAC key from ``$MOTORLAB_PACK_KEY`` (at least 16 characters); PackError if unset."""
    k = os.environ.get(KEY_ENV, "")
    if len(k) < MIN_KEY:
        raise PackError(f"{what} needs a secret of at least {MIN_KEY} characters in ${KEY_ENV}"
                        + (" (it is unset)" if not k else f" (it has {len(k)})"))
    return k.encode()


def _mac(key: bytes, index_bytes: bytes) -> str:
    return hmac.new(key, PACK_SCHEMA.encode() + b"\0" + index_bytes, hashlib.sha256).hexdigest()


def import_limit(max_bytes: int | None = None) -> int:
    if max_bytes is not None:
        if max_bytes <= 0:
            raise PackError(f"--max-bytes must be a positive number of bytes, got {max_bytes}")
        return max_bytes
    env = os.environ.get(MAX_ENV)
    if env:
        try:
            v = int(float(env))
        except ValueError:
            v = 0
        if v <= 0:
            raise PackError(f"${MAX_ENV} must be a positive number of bytes, got {env!r}")
        return v
    return DEFAULT_MAX_BYTES


def closure(store: Store, keys: Iterable[str]) -> list[str]:
    """Keys plus the chunk entries their manifests list (all must be present)."""
    walked = walk.walk(keys, store.manifest, inputs=False)
    return sorted(k for k, m in walked.items() if m is not None)


# -- export -----------------------------------------------------------------------------------------
def export(store: Store, keys: Iterable[str], dest: Path, *, key: bytes | None = None) -> dict:
    """Write a pack of ``keys`` (and their chunks) to ``dest`` atomically; ``key``: sign it."""
    keys = closure(store, keys)
    manifests: dict[str, bytes] = {}
    objects: dict[str, tuple[str, int]] = {}
    for k in keys:
        store.check(k, full=True)
        mname = store.manifest_path(k).relative_to(store.root).as_posix()
        manifests[mname] = store.read_manifest_bytes(k)
        for o in store.manifest(k)["outputs"]:  # type: ignore[index]
            oname = store.object_path(o["digest"]).relative_to(store.root).as_posix()
            objects[oname] = (o["digest"], o["size"])
    members = {n: {"sha256": hashlib.sha256(b).hexdigest(), "size": len(b)} for n, b in manifests.items()}
    members.update({n: {"sha256": d, "size": size} for n, (d, size) in objects.items()})
    index = {"schema": PACK_SCHEMA, "created": time.time(), "keys": keys, "members": members}
    index_bytes = json.dumps(index, indent=1).encode()
    dest = Path(dest)
    tmp = dest.with_name(f".{dest.name}.{uuid.uuid4().hex[:12]}.tmp")

    def add(tar: tarfile.TarFile, name: str, size: int, f) -> None:
        info = tarfile.TarInfo(name)
        info.size, info.mtime, info.mode = size, 0, 0o644
        tar.addfile(info, f)

    try:
        with tarfile.open(tmp, "w:gz") as tar:
            add(tar, "PACK.json", len(index_bytes), io.BytesIO(index_bytes))
            if key is not None:
                sig = json.dumps({"schema": SIG_SCHEMA, "alg": "hmac-sha256", "mac": _mac(key, index_bytes)}).encode()
                add(tar, "PACK.sig", len(sig), io.BytesIO(sig))
            for name in sorted(members):
                if name in manifests:
                    add(tar, name, len(manifests[name]), io.BytesIO(manifests[name]))
                else:
                    digest, size = objects[name]
                    with store.open_object(digest) as f:
                        add(tar, name, size, f)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        safepath.output_file(dest, "export --to")   # still not a device/FIFO/symlink: replace it
        os.replace(tmp, dest)
    finally:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
    return {"entries": len(keys), "files": len(members), "bytes": dest.stat().st_size, "signed": key is not None}


# -- import -----------------------------------------------------------------------------------------
class _Capped:
    """A read-only stream that refuses to deliver more than ``cap`` bytes in total."""

    def __init__(self, f, cap: int):
        self.f, self.cap, self.n = f, cap, 0

    def read(self, size: int = -1) -> bytes:
        if size is None or size < 0:
            size = CHUNK
        b = self.f.read(min(size, self.cap - self.n + 1))
        self.n += len(b)
        if self.n > self.cap:
            raise PackError(f"pack holds more data than its index lists (over {self.cap} bytes decompressed)")
        return b


def _write_file(path: Path, data: bytes) -> None:
    _store_mod._write_file(path, data)


def _read_member(tar: tarfile.TarFile, m: tarfile.TarInfo, limit: int) -> bytes:
    if m.size > limit:
        raise PackError(f"pack member {m.name} has {m.size} bytes (limit {limit})")
    f = tar.extractfile(m)
    data = f.read(limit + 1) if f else b""
    if len(data) != m.size:
        raise PackError(f"pack member {m.name} is truncated")
    return data


def _stream_to(tar: tarfile.TarFile, m: tarfile.TarInfo, dst: Path | None) -> str:
    """Copy member ``m`` to ``dst`` (or only hash it) in CHUNK pieces; returns its sha256."""
    f = tar.extractfile(m)
    h = hashlib.sha256()
    n = 0
    fd = os.open(dst, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o644) \
        if dst is not None else None
    try:
        while f is not None:
            b = f.read(CHUNK)
            if not b:
                break
            n += len(b)
            if n > m.size:
                raise PackError(f"pack member {m.name} is longer than its header says")
            h.update(b)
            if fd is not None:
                view = memoryview(b)
                while view:
                    view = view[os.write(fd, view):]
        if fd is not None:
            os.fsync(fd)
    finally:
        if fd is not None:
            os.close(fd)
    if n != m.size:
        raise PackError(f"pack member {m.name} is truncated")
    return h.hexdigest()


def _open_pack(path: Path):
    """The pack file, opened without blocking: a FIFO, device, socket or directory is refused
    (``O_NONBLOCK``, then fstat) before a byte is read."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except IsADirectoryError:
        raise PackError(f"pack {path} is a directory, not a pack file") from None
    except FileNotFoundError:
        raise PackError(f"pack {path} does not exist") from None
    except OSError as e:
        raise PackError(f"pack {path} cannot be opened ({e.strerror or e}); a pack is a regular file") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file (a FIFO, device or socket)"
        raise PackError(f"pack {path} is {kind}, not a pack file")
    return os.fdopen(fd, "rb")


def _signature_key(require: bool) -> bytes | None:
    """The key a ``PACK.sig`` is checked with: required (``--require-signature``), or whenever
    ``$MOTORLAB_PACK_KEY`` is set — then an invalid signature is refused even unasked."""
    if require:
        return pack_key("import --require-signature")
    k = os.environ.get(KEY_ENV, "")
    return k.encode() if len(k) >= MIN_KEY else None


def _check_index(index: Any) -> dict[str, dict]:
    if not isinstance(index, dict) or index.get("schema") != PACK_SCHEMA:
        raise PackError("PACK.json has the wrong schema")
    listed = index.get("members")
    if not isinstance(listed, dict):
        raise PackError("PACK.json lists no members")
    for name, meta in listed.items():
        if not isinstance(name, str) or not MEMBER.match(name):
            raise PackError(f"PACK.json lists {name!r}, which is not a store path")
        if not (isinstance(meta, dict) and isinstance(meta.get("size"), int) and meta["size"] >= 0
                and isinstance(meta.get("sha256"), str) and HEX64.match(meta["sha256"])):
            raise PackError(f"PACK.json has a malformed entry for {name}")
        if name.startswith("manifests/") and meta["size"] > MAX_MANIFEST:
            raise PackError(f"manifest {name} has {meta['size']} bytes (limit {MAX_MANIFEST})")
    return listed


def _read_index(tar: tarfile.TarFile, first: tarfile.TarInfo | None) -> tuple[bytes, dict[str, dict]]:
    """The pack's first member, its ``PACK.json`` index: ``(raw bytes, checked listing)``."""
    if first is None or first.name != "PACK.json" or not first.isreg():
        raise PackError("pack does not start with its PACK.json index")
    try:
        index_bytes = _read_member(tar, first, MAX_INDEX)
        return index_bytes, _check_index(bounded.loads_json(index_bytes, "PACK.json", MAX_INDEX))
    except (ValueError, UnicodeDecodeError) as e:
        if isinstance(e, PackError):
            raise
        raise PackError("PACK.json is not valid JSON") from None


def _check_signature(sig: bytes, index_bytes: bytes, require_signature: bool) -> bool:
    """Whether ``PACK.sig`` signs the index with this machine's key (False: no key to check
    with); raises when a key is set and the signature does not match."""
    sig_key = _signature_key(require_signature)
    if sig_key is None:
        return False
    try:
        mac = bounded.loads_json(sig).get("mac", "")
    except (ValueError, AttributeError, UnicodeDecodeError):
        mac = ""
    if not isinstance(mac, str) or not hmac.compare_digest(mac, _mac(sig_key, index_bytes)):
        raise PackError(f"pack signature does not match (forged, altered, or signed with another ${KEY_ENV})")
    return True


def _check_member(m: tarfile.TarInfo, listed: dict[str, dict], seen: set[str]) -> dict:
    """A member's index entry, once it is known to be a regular file the index lists once, of
    the listed size (``seen`` gains its name)."""
    if not m.isreg():
        raise PackError(f"pack member {_show(m.name)} is not a regular file")
    if m.name not in listed:
        raise PackError(f"pack member {_show(m.name)} is not listed in its index"
                        if MEMBER.match(m.name) else f"pack member {_show(m.name)} is not a store path")
    if m.name in seen:
        raise PackError(f"pack member {_show(m.name)} appears twice")
    seen.add(m.name)
    meta = listed[m.name]
    if m.size != meta["size"]:
        raise PackError(f"pack member {m.name} has {m.size} bytes, its index says {meta['size']}")
    return meta


def _check_closure(store: Store, manifests: dict[str, tuple[dict, bytes]],
                   objects: dict[str, tuple[int, Path | None]], referenced: set[str]) -> None:
    """Every manifest's objects are in the pack (of the right size) or already in the store,
    and every object of the pack is some manifest's."""
    for key, (man, _data) in manifests.items():
        for o in man["outputs"]:
            if o["digest"] in objects:
                if objects[o["digest"]][0] != o["size"]:
                    raise PackError(f"object {o['digest'][:12]} has the wrong size for manifest {key[:12]}")
            elif not store.has_object(o["digest"], o["size"]):
                raise PackError(f"manifest {key[:12]} needs object {o['digest'][:12]}, absent from pack and store")
    extra = sorted(set(objects) - referenced)
    if extra:
        raise PackError(f"pack object {extra[0][:12]} is not referenced by any manifest in the pack")


def _read_manifest_member(tar, m, meta: dict[str, Any], base: str) -> tuple[str, dict, bytes]:
    """(key, parsed manifest, bytes) of a ``manifests/<key>.json`` member, checked against the
    pack's index digest and the manifest schema."""
    data = _read_member(tar, m, MAX_MANIFEST)
    if hashlib.sha256(data).hexdigest() != meta["sha256"]:
        raise PackError(f"pack member {m.name} does not match its recorded digest")
    key = base[:-5]
    try:
        man = manifest_schema.parse(key, data, "pack manifest")
    except CorruptEntry as e:
        raise PackError(f"manifest {key[:12]} in the pack is invalid: {e.reason}") from None
    return key, man, data


def _receive(store: Store, path: Path, staging: Path, limit: int, require_signature: bool):
    """Read and check the whole pack, staging objects and manifests in ``staging``."""
    manifests: dict[str, tuple[dict, bytes]] = {}
    objects: dict[str, tuple[int, Path | None]] = {}
    signed = False
    raw = _open_pack(path)
    with raw:
        capped = _Capped(gzip.GzipFile(fileobj=raw, mode="rb"), MAX_INDEX + (64 << 10))
        try:
            tar = tarfile.open(fileobj=cast(Any, capped), mode="r|", bufsize=CHUNK, tarinfo=_BoundedTarInfo)  # a read-only stream
            it = iter(tar)
            index_bytes, listed = _read_index(tar, next(it, None))
            total = sum(meta["size"] for meta in listed.values())
            if total > limit:
                raise PackError(f"pack members add up to {total} bytes, over the import limit of {limit} "
                                f"(raise it with --max-bytes or ${MAX_ENV})")
            # headers (512 B each, and a long-name header at most) and the end-of-archive padding
            capped.cap = capped.n + total + 2048 * (len(listed) + 2) + (1 << 20)
            seen: set[str] = set()
            referenced: set[str] = set()
            n_manifests = sum(1 for n in listed if n.startswith("manifests/"))
            for m in it:
                if m.name == "PACK.sig" and not seen and not signed:
                    signed = _check_signature(_read_member(tar, m, 4096), index_bytes, require_signature)
                    continue
                if require_signature and not signed:
                    raise PackError("pack is not signed (--require-signature; export it with --sign)")
                meta = _check_member(m, listed, seen)
                base = m.name.rsplit("/", 1)[1]
                if m.name.startswith("manifests/"):
                    key, man, data = _read_manifest_member(tar, m, meta, base)
                    manifests[key] = (man, data)
                    referenced.update(o["digest"] for o in man["outputs"])
                else:
                    if meta["sha256"] != base:
                        raise PackError(f"object {m.name} does not match its content address")
                    if len(manifests) == n_manifests and base not in referenced:
                        raise PackError(f"pack object {base[:12]} is not referenced by any manifest in the pack")
                    dst = None if store.has_object(base, m.size) else staging / base
                    if _stream_to(tar, m, dst) != base:
                        raise PackError(f"object {m.name} does not match its content address")
                    objects[base] = (m.size, dst)
            if require_signature and not signed:
                raise PackError("pack is not signed (--require-signature; export it with --sign)")
            if seen != set(listed):
                raise PackError("pack members differ from its index (missing or extra files)")
        except (tarfile.TarError, EOFError, gzip.BadGzipFile, zlib.error, ValueError) as e:
            if isinstance(e, PackError):
                raise
            raise PackError(f"pack {path} is unreadable or truncated ({type(e).__name__}: {e})") from None
    _check_closure(store, manifests, objects, referenced)
    for key, (_man, data) in manifests.items():
        _write_file(staging / f"{key}.json", data)
    return manifests, objects, signed


def import_pack(store: Store, path: Path, *, require_signature: bool = False,
                max_bytes: int | None = None) -> dict:
    """Verify a pack completely, then add its entries to ``store`` (all or nothing)."""
    limit = import_limit(max_bytes)
    if require_signature:
        pack_key("import --require-signature")
    created = not os.path.lexists(store.root)
    try:
        store.require("import", create=True)
    except StoreError as e:
        raise PackError(str(e)) from None
    if not store.writable:
        raise PackError(f"store {store.root} is not writable")
    try:
        return _import_into(store, path, limit, require_signature)
    except BaseException:
        if created:
            _unmake(store.root)
        raise


def _unmake(root: Path) -> None:
    """Remove a store directory this import created, if it holds nothing but its marker and
    empty directories (a refused import leaves no store behind)."""
    try:
        for dirpath, dirnames, filenames in os.walk(root, topdown=False, followlinks=False):
            if any(f != _store_mod.MARKER or dirpath != str(root) for f in filenames):
                return
            for d in dirnames:
                os.rmdir(os.path.join(dirpath, d))
        marker = root / _store_mod.MARKER
        if os.path.lexists(marker):
            os.unlink(marker)
        os.rmdir(root)
    except OSError:
        pass


def _import_into(store: Store, path: Path, limit: int, require_signature: bool) -> dict:
    staging = store.stage_dir("import")
    added: list[str] = []
    try:
        try:
            manifests, objects, signed = _receive(store, Path(path), staging, limit, require_signature)
        except OSError as e:
            if e.errno in (errno.ENOSPC, errno.EDQUOT):
                raise PackError(f"disk full while staging the pack in {store.root}") from None
            raise
        # verified and staged: objects first, manifests last
        try:
            for dig, (_size, staged) in objects.items():
                if staged is not None:
                    store.place_object(dig, staged)
            for key in sorted(manifests):
                if store.link_manifest(key, staging / f"{key}.json"):
                    added.append(key)
        except (OSError, CorruptEntry, StoreError) as e:
            for key in added:     # all or nothing: take back what this import linked
                store.remove(key)
            added.clear()
            why = "disk full" if isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EDQUOT) else str(e)
            raise PackError(f"could not commit the pack into {store.root} ({why})") from None
        for key in sorted(manifests):
            store.update_index(manifests[key][0])
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return {"entries": len(manifests), "added": len(added), "objects": len(objects), "signed": signed}

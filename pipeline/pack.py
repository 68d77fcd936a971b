"""Export / import of store entries (for CI caches and moving stores between machines).

A pack is a gzip'd tar holding ``PACK.json`` (every member's sha256 and size), the manifests
and the objects they reference. Import verifies everything — member names, sizes, digests,
manifest schemas, that every referenced object is in the pack or the store — before the first
file enters the store; then objects go in first and manifests last (the store's commit order),
so an interrupted import leaves only invisible garbage.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import re
import tarfile
import time
import uuid
from pathlib import Path
from typing import Iterable

from pipeline.store import HEX64, CorruptEntry, Store

PACK_SCHEMA = "motorlab.pack/1"
MEMBER = re.compile(r"^(manifests/[0-9a-f]{2}/[0-9a-f]{64}\.json|objects/[0-9a-f]{2}/[0-9a-f]{64})$")


class PackError(ValueError):
    """A pack is malformed, truncated or tampered with; nothing was imported."""


def closure(store: Store, keys: Iterable[str]) -> list[str]:
    """Keys plus the chunk entries their manifests list (all must be present)."""
    out: list[str] = []
    seen: set[str] = set()
    todo = list(keys)
    while todo:
        k = todo.pop()
        if k in seen:
            continue
        seen.add(k)
        m = store.manifest(k)
        if m is None:
            continue
        out.append(k)
        todo.extend(m.get("chunks", []))
    return sorted(out)


def export(store: Store, keys: Iterable[str], dest: Path) -> dict:
    keys = closure(store, keys)
    members: dict[str, bytes] = {}
    for k in keys:
        store.check(k, full=True)
        mpath = store._man(k)
        members[mpath.relative_to(store.root).as_posix()] = mpath.read_bytes()
        for o in store.manifest(k)["outputs"]:  # type: ignore[index]
            opath = store._obj(o["digest"])
            members[opath.relative_to(store.root).as_posix()] = opath.read_bytes()
    index = {"schema": PACK_SCHEMA, "created": time.time(), "keys": keys,
             "members": {n: {"sha256": hashlib.sha256(b).hexdigest(), "size": len(b)} for n, b in members.items()}}
    tmp = dest.with_name(f".{dest.name}.{uuid.uuid4().hex}")
    with tarfile.open(tmp, "w:gz") as tar:
        for name, data in [("PACK.json", json.dumps(index, indent=1).encode())] + sorted(members.items()):
            info = tarfile.TarInfo(name)
            info.size, info.mtime, info.mode = len(data), 0, 0o644
            tar.addfile(info, io.BytesIO(data))
    os.replace(tmp, dest)
    return {"entries": len(keys), "files": len(members), "bytes": dest.stat().st_size}


def _read_pack(path: Path) -> tuple[dict, dict[str, bytes]]:
    files: dict[str, bytes] = {}
    try:
        with tarfile.open(path, "r:gz") as tar:
            for m in tar:
                if not m.isreg():
                    raise PackError(f"pack member {m.name!r} is not a regular file")
                if m.name != "PACK.json" and not MEMBER.match(m.name):
                    raise PackError(f"pack member {m.name!r} is not a store path")
                if m.name in files:
                    raise PackError(f"pack member {m.name!r} appears twice")
                f = tar.extractfile(m)
                files[m.name] = f.read() if f else b""
    except (tarfile.TarError, EOFError, OSError, ValueError) as e:
        if isinstance(e, PackError):
            raise
        raise PackError(f"pack {path} is unreadable or truncated ({type(e).__name__}: {e})") from None
    if "PACK.json" not in files:
        raise PackError("pack has no PACK.json index")
    try:
        index = json.loads(files.pop("PACK.json"))
    except ValueError:
        raise PackError("PACK.json is not valid JSON") from None
    if index.get("schema") != PACK_SCHEMA:
        raise PackError("PACK.json has the wrong schema")
    listed = index.get("members", {})
    if set(listed) != set(files):
        raise PackError("pack members differ from its index (missing or extra files)")
    for name, data in files.items():
        meta = listed[name]
        if meta.get("size") != len(data) or meta.get("sha256") != hashlib.sha256(data).hexdigest():
            raise PackError(f"pack member {name} does not match its recorded digest")
        if name.startswith("objects/") and hashlib.sha256(data).hexdigest() != name.rsplit("/", 1)[1]:
            raise PackError(f"object {name} does not match its content address")
    return index, files


def import_pack(store: Store, path: Path) -> dict:
    index, files = _read_pack(Path(path))
    objects = {n.rsplit("/", 1)[1]: d for n, d in files.items() if n.startswith("objects/")}
    manifests = {}
    for n, d in files.items():
        if not n.startswith("manifests/"):
            continue
        key = n.rsplit("/", 1)[1][:-5]
        try:
            m = json.loads(d)
            Store._check_manifest(key, m)
        except (ValueError, CorruptEntry) as e:
            raise PackError(f"manifest {key[:12]} in the pack is invalid: {e}") from None
        for o in m["outputs"]:
            if o["digest"] not in objects and not store._obj(o["digest"]).is_file():
                raise PackError(f"manifest {key[:12]} needs object {o['digest'][:12]}, absent from pack and store")
            if o["digest"] in objects and len(objects[o["digest"]]) != o["size"]:
                raise PackError(f"object {o['digest'][:12]} has the wrong size for manifest {key[:12]}")
        manifests[key] = d
    if not store.writable:
        raise PackError(f"store {store.root} is not writable")
    # verified: now objects first, manifests last (each atomically)
    tmp = store.root / "tmp" / f"import.{store.host}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True)
    try:
        from pipeline.store import _fsync_dir, _write_file

        for dig, data in objects.items():
            dst = store._obj(dig)
            if dst.is_file() and dst.stat().st_size == len(data):
                continue
            dst.parent.mkdir(parents=True, exist_ok=True)
            _write_file(tmp / dig, data)
            os.replace(tmp / dig, dst)
            _fsync_dir(dst.parent)
        added = 0
        for key, data in manifests.items():
            final = store._man(key)
            if final.exists():
                continue
            final.parent.mkdir(parents=True, exist_ok=True)
            _write_file(tmp / f"{key}.json", data)
            try:
                os.link(tmp / f"{key}.json", final)
                added += 1
            except FileExistsError:
                pass
            store._update_index(json.loads(data))
    finally:
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
    return {"entries": len(manifests), "added": added, "objects": len(objects)}

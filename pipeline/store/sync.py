"""Moving entries between a store and a remote: push, pull (every entry checked as it lands) and
verify."""
from __future__ import annotations

import concurrent.futures as cf
import errno
import hashlib
import logging
import os
import re
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

from motorlab.pipeline.store.remote_base import _RemoteBase
from motorlab.pipeline.store.remote_fs import CHUNK, RemoteError
from motorlab.pipeline.store.store import (
    HEX64,
    CorruptEntry,
    Store,
    StoreError,
)

log = logging.getLogger("motorlab.remote")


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



class _Sync(_RemoteBase):
    """Push, pull and verify for :class:`~motorlab.pipeline.store.remote.Remote`."""

    def push(self, store: Store, keys: Iterable[str]) -> Result:
        """Send the entries ``keys`` (and their chunk entries) that the remote lacks: local
        entries are checked first (a bad one is not sent), objects go up in parallel, then the
        manifests (chunk entries before the entries listing them), each only after its objects."""
        from motorlab.pipeline.store.pack import closure

        self.check(create=True)
        self.clean_tmp()
        res = Result()
        keys = closure(store, keys)
        res.entries = len(keys)
        have = self.has_manifests(keys)
        replace = have & self.bad_keys      # known bad there: ours replaces it
        have -= replace
        mans: dict[str, dict] = {}     # the local entries to send (checked), in closure order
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
            mans[k] = store.manifest(k) or {}
        if not mans:
            return res
        self.write_marker()
        todo = list(mans)
        failed = self._upload(store, {o["digest"]: o["size"] for k in todo for o in mans[k]["outputs"]}, res)
        chunks = {c for k in todo for c in mans[k].get("chunks", [])}
        order = [k for k in todo if k in chunks] + [k for k in todo if k not in chunks]
        ok = [k for k in order if not any(o["digest"] in failed for o in mans[k]["outputs"])]
        self._put_manifests(store, ok, chunks, replace, res)
        return res

    def _upload(self, store: Store, objs: dict[str, int], res: Result) -> set[str]:
        """Send the objects ``objs`` (digest → size) the remote lacks, in parallel; returns those
        that failed with a local error (their entries are not pushed). A RemoteError stops all."""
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
        return failed

    def _put_manifests(self, store: Store, ok: list[str], chunks: set[str], replace: set[str],
                       res: Result) -> None:
        """Write the manifests of ``ok`` (their objects are up): chunk entries first, then the
        entries listing them; a manifest known bad on the remote (``replace``) is overwritten."""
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
        seen: set[str] = set()
        local_ok, need = _local_closure(store, list(dict.fromkeys(keys)), seen)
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
        got = self._remote_closure(store, need, seen, res)
        res.entries = len(local_ok) + len(got) + len(res.refused)
        if not got:
            return res
        staging = store.stage_dir("pull")
        try:
            objs = {o["digest"]: o["size"] for m, _ in got.values() for o in m["outputs"]
                    if not store.has_object(o["digest"], o["size"])}
            bad = self._download(objs, staging)
            for d in objs:       # verified: objects first (atomic renames) ...
                if d not in bad:
                    store.place_object(d, staging / d)
                    res.objects += 1
                    res.bytes += objs[d]
            self._link_manifests(store, got, bad, staging, res)   # ... manifests last
        except OSError as e:
            why = "disk full" if e.errno in (errno.ENOSPC, errno.EDQUOT) else (e.strerror or str(e))
            raise RemoteError(f"pull from remote {self.name}: {why} writing to store {store.root}; "
                              f"{len(res.transferred)} entries were added, the others not") from None
        finally:
            import shutil

            shutil.rmtree(staging, ignore_errors=True)
        return res

    def _remote_closure(self, store: Store, need: list[str], seen: set[str],
                        res: Result) -> dict[str, tuple[dict, bytes]]:
        """The remote's manifests of ``need`` and of their chunk entries the local store lacks,
        level by level in parallel; refused and missing entries are noted in ``res``."""
        got: dict[str, tuple[dict, bytes]] = {}

        def one(k: str):
            try:
                return k, self.manifest(k), None
            except CorruptEntry as e:
                return k, None, e.reason

        level = need
        while level:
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
        return got

    def _download(self, objs: dict[str, int], staging: Path) -> dict[str, str]:
        """Fetch the objects ``objs`` (digest → size) into ``staging`` in parallel, each size-capped
        and digest-checked; returns the refused ones (digest → why). A RemoteError stops all."""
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
        return bad

    def _link_manifests(self, store: Store, got: dict[str, tuple[dict, bytes]], bad: dict[str, str],
                        staging: Path, res: Result) -> None:
        """Link the fetched manifests (chunk entries first); an entry with a refused object is
        refused whole and remembered in ``bad_keys``."""
        chunks = {c for m, _ in got.values() for c in m.get("chunks", [])}
        for k in sorted(got, key=lambda k: k not in chunks):
            m, raw = got[k]
            why = next((bad[o["digest"]] for o in m["outputs"] if o["digest"] in bad), None)
            if why:
                res.refused[k] = why
                self.bad_keys.add(k)
                log.warning("remote %s: entry %s (stage %s) refused: %s", self.name, k[:12],
                            m.get("stage", "?"), why)
                continue
            staged = staging / f"{k}.json"
            with open(staged, "xb") as out:
                out.write(raw)
                out.flush()
                os.fsync(out.fileno())
            if store.link_manifest(k, staged):
                store.update_index(m)
                res.transferred.append(k)
            else:
                res.skipped += 1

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


def _local_closure(store: Store, keys: list[str], seen: set[str]) -> tuple[list[str], list[str]]:
    """``(present, needed)``: the entries of ``keys`` and their chunk entries the local store has
    (followed through their manifests, so a cached pull touches nothing remote), and those it
    lacks. A corrupt local entry is quarantined and needed again."""
    local_ok: list[str] = []
    need: list[str] = []
    todo = keys
    while todo:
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
    return local_ok, need

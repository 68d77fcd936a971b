"""Issue 25, hardening second pass: what enters a store is schema-checked and bounded, no read
can block, names are names, secrets are never shown, adoption is explicit.

In-process tests on small synthetic entries (seconds each); the CLI-level ones (one error line,
the exit code, nothing written) are in test_hardening2_cli.py. Every read of something hostile
runs under a timeout (:func:`within`) so that a regression fails instead of hanging.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import stat
import tarfile
import threading
from pathlib import Path

import pytest

from motorlab.pipeline.core import safepath
from motorlab.pipeline.store import gc as gc_mod
from motorlab.pipeline.store.pack import PackError, export, import_pack
from motorlab.pipeline.store.remote import Remote, RemoteError, parse_url
from motorlab.pipeline.store.serialize import Part
from motorlab.pipeline.store.store import MARKER, CorruptEntry, Store, StoreError


def within(seconds: float, fn, *a, **k):
    """``fn(*a, **k)`` in a thread; fail (never hang) if it has not returned in ``seconds``."""
    out: dict = {}

    def run():
        try:
            out["value"] = fn(*a, **k)
        except BaseException as e:   # noqa: BLE001 (handed to the caller)
            out["error"] = e
    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"{getattr(fn, '__name__', fn)} blocked for over {seconds} s"
    if "error" in out:
        raise out["error"]
    return out.get("value")


@pytest.fixture(autouse=True)
def _unblock_fifos(tmp_path):
    """After each test, open every FIFO under tmp_path read-write once: a reader a regression
    left blocked in open()/read() wakes up, so the session ends instead of hanging at exit."""
    yield
    for dirpath, _dirs, files in os.walk(tmp_path):
        for f in files:
            p = os.path.join(dirpath, f)
            if stat.S_ISFIFO(os.lstat(p).st_mode):
                os.close(os.open(p, os.O_RDWR | os.O_NONBLOCK))


def key_of(i: int) -> str:
    return hashlib.sha256(f"entry {i}".encode()).hexdigest()


def commit(store: Store, i: int, **meta) -> str:
    k = key_of(i)
    data = json.dumps({"i": i}).encode()
    store.commit(k, "dict", [Part("values", "json", data)], {"stage": f"s{i}", **meta})
    return k


@pytest.fixture()
def stores(tmp_path):
    """(a local store with 10 entries, their keys, a file:// remote holding them, a fresh store)."""
    src = Store(tmp_path / "src")
    keys = [commit(src, i) for i in range(10)]
    (tmp_path / "remote").mkdir()
    r = Remote("share", f"file://{tmp_path / 'remote'}")
    res = r.push(src, keys)
    assert len(res.transferred) == 10
    return src, keys, r, Store(tmp_path / "dst")


def rewrite_manifest(path: Path, **changes) -> None:
    m = json.loads(path.read_text())
    m.update(changes)
    path.write_text(json.dumps(m))


# -- Bad 1: one manifest schema wherever a manifest enters -------------------------------------
MALFORMED = {"components-list": {"components": []}, "chunks-int": {"chunks": 5},
             "inputs-int": {"components": {"inputs": 7}}, "size-bool": None, "dup-output": None,
             "chunks-not-keys": {"chunks": ["x"]}, "stage-newline": {"stage": "a\nb"},
             "created-string": {"created": "yesterday"}}


def _malform(m: dict, case: str) -> dict:
    m = dict(m)
    if case == "size-bool":
        m["outputs"] = [dict(m["outputs"][0], size=True)]
    elif case == "dup-output":
        m["outputs"] = m["outputs"] * 2
    else:
        m.update(MALFORMED[case])
    return m


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_manifests_are_refused_by_the_schema(tmp_path, case):
    s = Store(tmp_path / "s")
    k = commit(s, 0)
    good = s.manifest(k)
    with pytest.raises(CorruptEntry, match="manifest"):
        Store.check_manifest(k, _malform(good, case))
    # ... in the store's own reads: verify reports it, gc keeps working (it raised TypeError before)
    path = s.manifest_path(k)
    path.write_text(json.dumps(_malform(good, case)))
    with pytest.raises(CorruptEntry):
        Store(s.root).check(k)
    gc_mod.collect(Store(s.root), 30.0, yes=False)


@pytest.mark.parametrize("case", ["components-list", "chunks-int", "inputs-int"])
def test_import_refuses_a_pack_with_a_malformed_manifest_and_makes_no_store(tmp_path, case):
    s = Store(tmp_path / "s")
    k = commit(s, 0)
    pack = tmp_path / "p.tgz"
    export(s, [k], pack)
    # rewrite the manifest inside the pack with its digests fixed up (what a forger can do)
    forged = _forge_pack(pack, lambda name, data: json.dumps(_malform(json.loads(data), case)).encode()
                         if name.startswith("manifests/") else data)
    dst = tmp_path / "new-store"
    with pytest.raises(PackError, match="invalid"):
        import_pack(Store(dst), forged)
    assert not dst.exists(), "a refused import created the store directory"


def _forge_pack(pack: Path, change) -> Path:
    members = {}
    with tarfile.open(pack, "r:gz") as t:
        for m in t:
            members[m.name] = t.extractfile(m).read()
    index = json.loads(members.pop("PACK.json"))
    members.pop("PACK.sig", None)
    members = {n: change(n, d) for n, d in members.items()}
    index["members"] = {n: {"sha256": hashlib.sha256(d).hexdigest(), "size": len(d)} for n, d in members.items()}
    out = pack.with_name("forged.tgz")
    with tarfile.open(out, "w:gz") as t:
        for n, d in [("PACK.json", json.dumps(index).encode())] + sorted(members.items()):
            info = tarfile.TarInfo(n)
            info.size = len(d)
            t.addfile(info, io.BytesIO(d))
    return out


# -- Poor: deep documents are a clean refusal --------------------------------------------------
def test_deep_json_and_toml_are_refused_not_recursion_errors(tmp_path):
    from motorlab.pipeline.core import bounded

    deep = b"[" * 100_000 + b"]" * 100_000
    with pytest.raises(bounded.TooDeep):
        bounded.loads_json(deep)
    with pytest.raises(bounded.TooDeep):
        bounded.loads_toml(b"a = " + deep)
    s = Store(tmp_path / "s")
    k = commit(s, 0)
    s.manifest_path(k).write_bytes(b'{"a": ' + deep + b"}")
    with pytest.raises(CorruptEntry, match="nests deeper"):
        Store(s.root).manifest(k)
    assert bounded.loads_json(b'{"a": "[[[[", "b": [[1]]}') == {"a": "[[[[", "b": [[1]]}


# -- Poor + Bad 2: a pull refuses bad entries one by one and never blocks -----------------------
def _remote_path(r: Remote, rel: str) -> Path:
    return Path(r.root) / rel


@pytest.mark.parametrize("what", ["fifo-object", "fifo-manifest", "dir-object", "symlink-manifest",
                                  "deep-manifest", "malformed-manifest"])
def test_pull_refuses_one_bad_entry_and_pulls_the_rest(stores, tmp_path, what):
    src, keys, r, dst = stores
    bad = keys[3]
    m = src.manifest(bad)
    obj = _remote_path(r, r.obj_rel(m["outputs"][0]["digest"]))
    man = _remote_path(r, r.man_rel(bad))
    if what == "fifo-object":
        obj.unlink()
        os.mkfifo(obj)
        rewrite_manifest(man, outputs=[dict(m["outputs"][0], size=40 << 20)])   # claims 40 MiB
    elif what == "fifo-manifest":
        man.unlink()
        os.mkfifo(man)
    elif what == "dir-object":
        obj.unlink()
        obj.mkdir()
    elif what == "symlink-manifest":
        man.unlink()
        man.symlink_to(_remote_path(r, r.man_rel(keys[4])))
    elif what == "deep-manifest":
        man.write_bytes(b'{"x": ' + b"[" * 100_000 + b"]" * 100_000 + b"}")
    else:
        rewrite_manifest(man, chunks=5)
    res = within(60, r.pull, dst, keys)
    assert list(res.refused) == [bad], res
    assert sorted(res.transferred) == sorted(k for k in keys if k != bad)
    assert Store(dst.root).manifest(bad) is None
    n, problems = within(60, r.verify)
    assert n == 10 and problems, problems


def test_import_of_a_fifo_does_not_block(tmp_path):
    fifo = tmp_path / "pack.tgz"
    os.mkfifo(fifo)
    with pytest.raises(PackError, match="not a regular file"):
        within(20, import_pack, Store(tmp_path / "s"), fifo)
    assert not (tmp_path / "s").exists()


# -- Bad 3: tar headers are bounded like members ------------------------------------------------
@pytest.mark.parametrize("kind", [tarfile.GNUTYPE_LONGNAME, tarfile.XHDTYPE])
def test_a_huge_long_name_or_pax_header_is_refused_before_it_is_read(tmp_path, kind):
    s = Store(tmp_path / "s")
    k = commit(s, 0)
    pack = tmp_path / "p.tgz"
    export(s, [k], pack)
    with tarfile.open(pack, "r:gz") as t:
        first = t.extractfile(t.next()).read()
    bomb = tmp_path / "bomb.tgz"
    claimed = 400 << 20
    import gzip

    with gzip.open(bomb, "wb") as g:
        info = tarfile.TarInfo("PACK.json")
        info.size = len(first)
        g.write(info.tobuf(format=tarfile.USTAR_FORMAT) + first + b"\0" * (-len(first) % 512))
        hdr = tarfile.TarInfo("././@LongLink")
        hdr.type, hdr.size = kind, claimed
        g.write(hdr.tobuf(format=tarfile.USTAR_FORMAT))
        chunk = b"a" * (1 << 20)
        for _ in range(8):   # 8 MiB of the claimed 400: enough for the old code to swallow the lot
            g.write(chunk)
    with pytest.raises(PackError) as e:
        within(60, import_pack, Store(tmp_path / "t"), bomb)
    assert "header" in str(e.value) and len(str(e.value)) < 300
    assert not (tmp_path / "t").exists()


# -- Poor: a valid key refuses an invalid signature even unasked -------------------------------
def test_an_invalid_signature_is_refused_when_the_key_is_set(tmp_path, monkeypatch):
    s = Store(tmp_path / "s")
    k = commit(s, 0)
    pack = tmp_path / "p.tgz"
    export(s, [k], pack, key=b"the-right-key-0123456789")
    monkeypatch.setenv("MOTORLAB_PACK_KEY", "another-key-0123456789")
    with pytest.raises(PackError, match="signature does not match"):
        import_pack(Store(tmp_path / "d"), pack)
    assert not (tmp_path / "d").exists()
    monkeypatch.setenv("MOTORLAB_PACK_KEY", "the-right-key-0123456789")
    assert import_pack(Store(tmp_path / "d"), pack)["signed"]


# -- Poor: a SIGKILLed push's temp files are cleaned by the next push ---------------------------
def test_a_later_push_cleans_what_a_killed_push_left_in_tmp(stores, tmp_path):
    src, keys, r, _ = stores
    tmpdir = Path(r.root) / "tmp"
    tmpdir.mkdir(exist_ok=True)
    import socket
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    left = tmpdir / f"abcdef.{socket.gethostname()}.{dead}.0123456789ab"
    left.write_bytes(b"partial")
    other = tmpdir / "not-ours"      # unknown writer, recent: kept
    other.write_bytes(b"?")
    r2 = Remote("share", r.url)
    r2.push(src, [commit(src, 99)])
    assert not left.exists() and other.exists()


# -- Bad 4 + Poor: names are names, \Z-anchored --------------------------------------------------
@pytest.mark.parametrize("name", ["x\n", "a.b\n", "ok\n"])
def test_a_trailing_newline_is_not_a_name(name):
    with pytest.raises(safepath.UnsafePath):
        safepath.check_name(name, "pin name")
    assert not safepath.is_digest("a" * 64 + "\n")


@pytest.mark.parametrize("name", ["a.b", "a b", "x\n", "-x", "", "a" * 65, "ｌａｂ"])
def test_remote_names_that_would_break_the_config_are_refused(tmp_path, monkeypatch, name):
    from motorlab.pipeline.store.remote_config import add_remote, config_path

    monkeypatch.chdir(tmp_path)
    with pytest.raises(RemoteError, match="not a plain name"):
        add_remote(name, f"file://{tmp_path}/r", start=tmp_path)
    assert not config_path(tmp_path).exists()


# -- Poor: secrets are never printed or stored -------------------------------------------------
@pytest.mark.parametrize("url", ["s3://AKIAKEY:SuperSecret@bucket/p", "s3://bucket/p?aws_secret_access_key=SuperSecret",
                                 "gs://bucket/p#SuperSecret", "s3://SuperSecret@bucket"])
def test_credentials_in_a_url_are_refused_and_redacted(tmp_path, url):
    from motorlab.pipeline.store.remote_config import add_remote, config_path

    with pytest.raises(RemoteError) as e:
        parse_url("lab", url)
    assert "SuperSecret" not in str(e.value) and "AWS_ACCESS_KEY_ID" in str(e.value)
    with pytest.raises(RemoteError) as e:
        add_remote("lab", url, start=tmp_path)
    assert "SuperSecret" not in str(e.value)
    assert not config_path(tmp_path).exists()
    from motorlab.pipeline.store.remote import redact

    assert "SuperSecret" not in redact(f"error talking to {url}: x")


# -- Poor: adoption of an older store is explicit ------------------------------------------------
def test_an_unmarked_store_is_refused_by_gc_repair_and_import_until_adopted(tmp_path):
    s = Store(tmp_path / "old")
    k = commit(s, 0)
    (s.root / MARKER).unlink()
    junk = s.root / "objects" / "ab" / ("ab" + "0" * 62)
    junk.parent.mkdir(exist_ok=True)
    junk.write_bytes(b"digest-named file")
    old = Store(s.root)
    assert old.kind() == "legacy"
    with pytest.raises(StoreError, match="verify --adopt"):
        gc_mod.collect(old, 0.0, yes=True)
    pack = tmp_path / "p.tgz"
    src = Store(tmp_path / "src")
    export(src, [commit(src, 1)], pack)
    with pytest.raises(PackError, match="verify --adopt"):
        import_pack(Store(s.root), pack)
    assert not old.writable           # runs do not adopt it either
    assert junk.exists() and not (s.root / MARKER).exists()
    assert Store(s.root).manifest(k) is not None   # still readable
    assert Store(s.root).adopt() and Store(s.root).kind() == "store"
    assert not Store(s.root).adopt()


# -- Bad 5: only regular files are replaced ------------------------------------------------------
def test_output_file_refuses_to_replace_a_fifo_or_device(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for p in (fifo, Path("/dev/null")):
        with pytest.raises(safepath.UnsafePath, match="not a regular file"):
            safepath.output_file(p, "export --to")
    (tmp_path / "f").write_text("x")
    assert safepath.output_file(tmp_path / "f") == tmp_path / "f"


# -- Poor: the skops trust check refuses by name before importing -------------------------------
def test_skops_trust_check_refuses_a_test_module_without_importing_it(monkeypatch):
    import sys

    from motorlab.pipeline.store import serialize

    monkeypatch.delitem(sys.modules, "scipy.conftest", raising=False)
    assert not serialize._trusted_type("scipy.conftest.SomeClass")
    assert "scipy.conftest" not in sys.modules
    assert serialize._trusted_type("sklearn.neighbors._regression.KNeighborsRegressor")


# -- Poor: a pull onto a full disk names the store -----------------------------------------------
def test_a_pull_onto_a_full_disk_names_the_store(stores, monkeypatch):
    import errno

    src, keys, r, dst = stores

    def full(self, digest, size, path):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))
    monkeypatch.setattr(Remote, "fetch_object", full)
    with pytest.raises(RemoteError) as e:
        r.pull(dst, keys)
    assert "disk full" in str(e.value) and str(dst.root) in str(e.value)
    assert list(Store(dst.root).keys()) == []

"""Promise 5: no pickle, no path tricks, no symlinks. Planted payloads are refused, nothing is
executed (a marker file would appear) and nothing outside the store is written or removed."""
from __future__ import annotations

import hashlib
import io
import json
import os
import pickle
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from motorlab.pipeline.store.serialize import encode
from motorlab.pipeline.store.store import SCHEMA, CorruptEntry, Store, StoreError
from tests.reliability.harness import tree_snapshot

KEY = hashlib.sha256(b"planted").hexdigest()


class Payload:
    """Unpickling this runs code that writes a marker file."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').write('pwned')",))


def plant(store: Store, key: str, outputs: list[tuple[str, str, bytes]], kind="dict", **extra) -> None:
    """Write blobs and a schema-valid manifest (correct digests and sizes) by hand."""
    outs = []
    for name, fmt, data in outputs:
        d = hashlib.sha256(data).hexdigest()
        p = store.root / "objects" / d[:2] / d
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
        outs.append({"name": name, "format": fmt, "digest": d, "size": len(data)})
    m = {"schema": SCHEMA, "key": key, "kind": kind, "outputs": outs, "stage": "planted", **extra}
    mp = store.root / "manifests" / key[:2] / f"{key}.json"
    mp.parent.mkdir(parents=True, exist_ok=True)
    mp.write_text(json.dumps(m))


def npz_with_object_array(marker: Path) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, data=np.array([Payload(marker)], dtype=object))   # savez pickles object arrays
    return buf.getvalue()


def object_npy_in_zip(marker: Path) -> bytes:
    raw = io.BytesIO()
    np.save(raw, np.array([Payload(marker), 1], dtype=object), allow_pickle=True)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("data.npy", raw.getvalue())
    return buf.getvalue()


@pytest.fixture()
def env(tmp_path):
    store = Store(tmp_path / "store")
    store.root.mkdir()
    assert store.writable      # a marked store (issue 25: an unmarked one is never written to)
    os.rmdir(store.root / "tmp")   # (left by the writability probe; some tests plant tmp/ themselves)
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "precious.txt").write_text("keep me")
    old = outside / "old.a.1.b"
    old.write_text("old file named like a temp dir")
    os.utime(old, (time.time() - 10 * 86400,) * 2)
    marker = tmp_path / "MARKER"
    yield store, outside, marker
    assert not marker.exists(), "a planted payload was executed"
    assert (outside / "precious.txt").read_text() == "keep me"
    assert old.read_text() == "old file named like a temp dir", "cleanup followed a symlink"


PAYLOADS = {
    "npz_object_array": lambda m: [("arrays", "npz", npz_with_object_array(m))],
    "object_npy_in_npz": lambda m: [("arrays", "npz", object_npy_in_zip(m))],
    "pickle_as_json": lambda m: [("values", "json", pickle.dumps(Payload(m)))],
    "pickle_as_npz": lambda m: [("arrays", "npz", pickle.dumps(Payload(m)))],
    "raw_object_npy_as_npz": lambda m: [("arrays", "npz", b"PK\x03\x04" + pickle.dumps(Payload(m)))],
}


@pytest.mark.parametrize("payload", sorted(PAYLOADS))
@pytest.mark.parametrize("kind", ["dict", "ndarray"])
def test_pickle_payloads_are_refused(env, payload, kind):
    store, outside, marker = env
    plant(store, KEY, PAYLOADS[payload](marker), kind=kind)
    with pytest.raises(CorruptEntry):
        store.load(KEY)
    with pytest.raises(CorruptEntry):
        store.check(KEY)


def test_skops_blob_naming_an_untrusted_type_is_refused(env, tmp_path, monkeypatch):
    store, outside, marker = env
    import skops.io as sio

    mod = tmp_path / "evilmod.py"
    mod.write_text(f"class Evil:\n    def __setstate__(self, s):\n        open({str(marker)!r}, 'w').write('x')\n"
                   f"    def fit(self):\n        pass\n    def get_params(self):\n        return {{}}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import evilmod

    blob = sio.dumps(evilmod.Evil())
    plant(store, KEY, [("model", "skops", blob)])
    with pytest.raises(CorruptEntry, match="untrusted"):
        store.load(KEY)


def test_skops_blob_calling_builtins_eval_is_refused(env):
    """A hand-edited skops file whose node rebuilds ``builtins.eval(<code>)``: 'builtins' is not
    a trusted prefix (only plain data types are)."""
    store, outside, marker = env
    import skops.io as sio

    blob = sio.dumps({"a": 1})
    zin = zipfile.ZipFile(io.BytesIO(blob))
    schema = json.loads(zin.read("schema.json"))
    schema["content"]["a"] = {"__class__": "eval", "__module__": "builtins", "__loader__": "ConstructorFromReduceNode",
                              "__id__": 99, "is_self_referential": False,
                              "content": {"__class__": "tuple", "__module__": "builtins", "__loader__": "TupleNode",
                                          "__id__": 98, "is_self_referential": False,
                                          "content": [{"__class__": "str", "__module__": "builtins",
                                                       "__loader__": "JsonNode", "__id__": 97,
                                                       "is_self_referential": False, "is_json": True,
                                                       "content": json.dumps(f"open({str(marker)!r},'w')")}]}}
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for n in zin.namelist():
            z.writestr(n, json.dumps(schema) if n == "schema.json" else zin.read(n))
    plant(store, KEY, [("model", "skops", out.getvalue())])
    assert sio.get_untrusted_types(data=out.getvalue()) == ["builtins.eval"]   # the crafted node is valid
    with pytest.raises(CorruptEntry, match="untrusted.*builtins.eval"):
        store.load(KEY)


BAD_OUTPUTS = {
    "dotdot_name": {"name": "../../evil", "digest": "a" * 64},
    "dotdot_digest": {"name": "arrays", "digest": "../../../outside/precious.txt"},
    "absolute_digest": {"name": "arrays", "digest": "/etc/passwd"},
    "backslash_name": {"name": "..\\evil", "digest": "a" * 64},
    "nul_name": {"name": "a\x00b", "digest": "a" * 64},
    "uppercase_digest": {"name": "arrays", "digest": "A" * 64},
}


@pytest.mark.parametrize("case", sorted(BAD_OUTPUTS))
def test_manifest_paths_are_refused_before_anything_is_read(env, case):
    store, outside, marker = env
    o = {"format": "npz", "size": 7, **BAD_OUTPUTS[case]}
    m = {"schema": SCHEMA, "key": KEY, "kind": "dict", "outputs": [o], "stage": "planted"}
    mp = store.root / "manifests" / KEY[:2] / f"{KEY}.json"
    mp.parent.mkdir(parents=True)
    mp.write_text(json.dumps(m))
    with pytest.raises(CorruptEntry, match="manifest"):
        store.load(KEY)
    with pytest.raises(CorruptEntry):
        store.has(KEY)


def test_bad_keys_are_refused(env):
    store, outside, marker = env
    for k in ("../../x", "/etc/passwd", "a" * 63, "g" * 64):
        with pytest.raises(StoreError):
            store.manifest(k)
    # a stray file with a non-key name is not an entry
    (store.root / "manifests" / "..").mkdir(parents=True, exist_ok=True)
    d = store.root / "manifests" / "zz"
    d.mkdir(parents=True)
    (d / "notakey.json").write_text("{}")
    assert list(store.keys()) == []


def _good_entry(store: Store) -> tuple[str, dict]:
    kind, parts = encode({"x": np.arange(10.0)})
    key = hashlib.sha256(b"good").hexdigest()
    return key, store.commit(key, kind, parts, {"stage": "good"})


def test_symlinked_object_is_refused(env):
    store, outside, marker = env
    key, m = _good_entry(store)
    o = m["outputs"][0]
    path = store._obj(o["digest"])
    copy = outside / "copy.npz"
    copy.write_bytes(path.read_bytes())
    before = tree_snapshot(outside)
    path.unlink()
    path.symlink_to(copy)                 # same bytes, right digest, but outside the store
    with pytest.raises(CorruptEntry, match="regular|symlink"):
        store.load(key)
    with pytest.raises(CorruptEntry):
        store.has(key)
    store.quarantine(key, "symlinked object")
    assert tree_snapshot(outside) == before
    # a recompute replaces the symlink by a real object instead of writing through it
    kind, parts = encode({"x": np.arange(10.0)})
    store.commit(key, kind, parts, {"stage": "good"})
    assert not path.is_symlink()
    store.check(key)
    assert tree_snapshot(outside) == before


@pytest.mark.parametrize("which", ["manifests", "objects", "tmp", "verified", "locks", "index"])
def test_symlinked_store_dirs_pointing_outside(env, which):
    """A planted ``<dir>/ab -> outside`` (or ``tmp -> outside``): reads refuse, writes refuse,
    cleanup does not follow it, quarantine moves the link itself."""
    store, outside, marker = env
    key = hashlib.sha256(b"good").hexdigest()
    kind, parts = encode({"x": np.arange(10.0)})
    digest = hashlib.sha256(parts[0].data).hexdigest()
    sub = {"manifests": key[:2], "objects": digest[:2], "verified": None, "tmp": None, "locks": None,
           "index": None}[which]
    link = store.root / which / sub if sub else store.root / which
    link.parent.mkdir(parents=True, exist_ok=True)
    if which == "manifests":  # a valid-looking manifest lives outside
        m = {"schema": SCHEMA, "key": key, "kind": "dict", "stage": "x",
             "outputs": [{"name": "arrays", "format": "npz", "digest": digest, "size": len(parts[0].data)}]}
        (outside / f"{key}.json").write_text(json.dumps(m))
    link.symlink_to(outside, target_is_directory=True)
    before = tree_snapshot(outside)
    try:
        store.commit(key, kind, parts, {"stage": "good"})
        committed = True
    except StoreError as e:
        committed = False
        assert str(store.root) in str(e)
    if which in ("manifests", "objects", "tmp"):
        assert not committed
    store.clean_tmp()
    Store(store.root).clean_tmp(max_age=0)
    if which == "manifests":
        with pytest.raises(CorruptEntry, match="symlink"):
            store.manifest(key)
        assert key not in list(store.keys())    # verify and gc never act through it
        assert link in store.links()            # ... but it is visible
        store.quarantine(key, "symlinked manifest dir")
        assert not os.path.lexists(link)        # the link was moved aside, not its target
    assert tree_snapshot(outside) == before
    assert not marker.exists()


def test_symlinked_manifest_file_is_refused(env):
    store, outside, marker = env
    key, m = _good_entry(store)
    mp = store._man(key)
    (outside / "m.json").write_text(mp.read_text())
    mp.unlink()
    mp.symlink_to(outside / "m.json")
    before = tree_snapshot(outside)
    with pytest.raises(CorruptEntry, match="regular file|symlink"):
        store.load(key)
    store.quarantine(key, "symlinked manifest")
    assert not os.path.lexists(mp)
    assert tree_snapshot(outside) == before


def test_fifo_as_object_does_not_hang(env):
    store, outside, marker = env
    key, m = _good_entry(store)
    p = store._obj(m["outputs"][0]["digest"])
    p.unlink()
    os.mkfifo(p)
    with pytest.raises(CorruptEntry):
        store.load(key)


def test_planted_pickle_through_the_engine(primed, tmp_path):
    """The toy's train_data entry is replaced by a pickle payload with a correct manifest:
    `motorlab run` refuses it, quarantines it and recomputes; `verify` names it."""
    ws = primed
    marker = tmp_path / "MARKER"
    keys = ws.keys("experiment=toy")
    s = Store(ws.store)
    s._man(keys["train_data"]).unlink()
    plant(s, keys["train_data"], [("arrays", "npz", npz_with_object_array(marker))], stage="train_data")
    v = ws.run("verify", "--store", str(ws.store), check=False)
    assert v.returncode != 0 and keys["train_data"] in v.stdout and "stage=train_data" in v.stdout
    s._man(keys["predictor"]).unlink()
    n0 = len(ws.executions())
    ws.run("run", "experiment=toy", "outputs=[predictor]")
    assert {n.split("#")[0] for n, _ in ws.executions()[n0:]} == {"train_data", "predictor"}
    assert not marker.exists()
    s.check(keys["train_data"], full=True)


def test_gc_and_verify_do_not_act_through_a_symlinked_manifest_dir(env, tmp_path):
    """`motorlab gc --yes` must not delete an (old, unreachable-looking) manifest that lives
    outside the store behind a planted symlink; `verify --repair` must not move it either."""
    import sys

    from tests import forkrun
    from tests.helpers import ROOT

    store, outside, marker = env
    key = hashlib.sha256(b"outside").hexdigest()
    m = {"schema": SCHEMA, "key": key, "kind": "dict", "stage": "x",
         "outputs": [{"name": "a", "format": "json", "digest": "a" * 64, "size": 2}]}
    (outside / f"{key}.json").write_text(json.dumps(m))
    os.utime(outside / f"{key}.json", (1, 1))
    (store.root / "manifests").mkdir(parents=True)
    (store.root / "manifests" / key[:2]).symlink_to(outside, target_is_directory=True)
    before = tree_snapshot(outside)
    env_ = dict(os.environ, PYTHONPATH=str(ROOT))
    for cmd in (["gc", "--yes", "--keep-days", "0"], ["verify", "--repair"]):
        p = forkrun.run([sys.executable, "-m", "motorlab.pipeline", *cmd, "--store", str(store.root)],
                        capture_output=True, text=True, env=env_, cwd=tmp_path)
        assert p.returncode == 0, p.stderr
        assert "symlink" in p.stderr, p.stderr      # reported loudly
    assert tree_snapshot(outside) == before

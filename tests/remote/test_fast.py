"""Issue 17, in process (fast, for CI): the acceptance bullets with a real Engine on the toy plant
against moto's S3 server; tests/remote/test_remote.py drives the same through the CLI (slow)."""
from __future__ import annotations

import os
import time

import pytest

from motorlab.pipeline.cli.app import build, compose, to_plain
from motorlab.pipeline.store.remote import Remote, RemoteError
from motorlab.pipeline.store.store import Store
from tests.remote.conftest import free_port
from tests.remote.test_remote import _boto, _split


def _engine(store, *extra):
    plain = to_plain(compose(["experiment=toy", f"store={store}", *extra]))
    graph, engine, targets = build(plain)
    return graph, engine, targets


def _keys(graph, engine, targets):
    keys = [engine.key(n) for n in graph.needed(targets)]
    return keys + [engine.render_key()]


def test_push_pull_then_a_run_executes_nothing_and_a_flipped_byte_is_refused(s3, tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    g, e, t = _engine(a)
    e.run(t, load=False)
    assert len(e.executed) == 8                                   # toy: 8 stages
    r = Remote("lab", s3)
    res = r.push(e.store, _keys(g, e, t))
    assert len(res.transferred) == 9 and not res.refused          # 8 stages + a chunk entry
    g2, e2, t2 = _engine(b)
    res = Remote("lab", s3).pull(e2.store, _keys(g2, e2, t2))
    assert len(res.transferred) == 9 and res.missing == [e2.render_key()]   # never rendered in a
    assert all(it.status == "cached" for it in e2.plan(t2))
    e2.run(t2, load=False)
    assert e2.executed == []                                     # nothing computed
    # a flipped byte in the predictor's object on the remote
    pred = e.key("predictor")
    d = e.store.manifest(pred)["outputs"][0]["digest"]
    cl = _boto(os.environ["AWS_ENDPOINT_URL"])
    bucket, prefix = _split(s3)
    okey = f"{prefix}/objects/{d[:2]}/{d}"
    data = bytearray(cl.get_object(Bucket=bucket, Key=okey)["Body"].read())
    data[len(data) // 3] ^= 0x40
    cl.put_object(Bucket=bucket, Key=okey, Body=bytes(data))
    g3, e3, t3 = _engine(c, f"remote.url={s3}", "remote.pull=true")   # the run-cache pulls
    e3.run(t3, load=False)
    assert e3.executed == ["predictor"]                          # refused, recomputed; nothing else
    assert Store(c).manifest(pred) is not None


def test_bad_remotes_fail_in_one_line_quickly_and_write_nothing(s3, tmp_path, monkeypatch):
    store = Store(tmp_path / "never")
    cases = []
    monkeypatch.setenv("AWS_ENDPOINT_URL", f"http://127.0.0.1:{free_port()}")
    cases.append(("unreachable", s3, "cannot reach"))
    for name, url, words in cases + [("nobucket", "s3://no-such-bucket-17/x", "does not exist")]:
        if name == "nobucket":
            monkeypatch.setenv("AWS_ENDPOINT_URL", os.environ["AWS_ENDPOINT_URL_OK"])
        t0 = time.time()
        for op in ("push", "pull"):
            with pytest.raises(RemoteError) as ei:
                getattr(Remote(name, url), op)(store, ["ab" * 32])
            msg = str(ei.value)
            assert "\n" not in msg and msg.startswith(f"remote {name} ({url}): ") and words in msg, msg
        assert time.time() - t0 < 20
    monkeypatch.delenv("AWS_ACCESS_KEY_ID")
    monkeypatch.delenv("AWS_SECRET_ACCESS_KEY")
    with pytest.raises(RemoteError, match="remote nocreds .*no credentials"):
        Remote("nocreds", s3).pull(store, ["ab" * 32])
    with pytest.raises(RemoteError, match="remote odd: unknown scheme 'ftp://'"):
        Remote("odd", "ftp://x/y")
    assert not store.root.exists()


def test_remote_block_is_checked(tmp_path):
    from motorlab.pipeline.config.schema import ConfigError

    for bad, words in [("+remote.nope=1", "remote.nope: unknown key"), ("remote.pull=yes", "remote.pull: expected true or false")]:
        with pytest.raises(ConfigError, match=words):
            _engine(tmp_path / "s", bad)
    with pytest.raises(RemoteError, match="no remote named 'ghost'"):
        _engine(tmp_path / "s", "remote.name=ghost", "remote.pull=true")
    g, e, t = _engine(tmp_path / "s")                   # defaults: off
    assert e.store.remote is None


def test_s3_bad_entries_are_refused_one_by_one_and_the_rest_pulled(s3, tmp_path):
    """Issue 25: malformed (`chunks: 5`), 100k-deep and lying-size manifests on S3 each refuse
    their entry only; the others are pulled; nothing of a refused entry is linked."""
    import json

    from tests.reliability.test_hardening2 import commit, within

    src = Store(tmp_path / "src")
    keys = [commit(src, i) for i in range(6)]
    r = Remote("lab", s3)
    assert len(r.push(src, keys).transferred) == 6
    cl = _boto(os.environ["AWS_ENDPOINT_URL"])
    bucket, prefix = _split(s3)

    def put_manifest(k, body: bytes):
        cl.put_object(Bucket=bucket, Key=f"{prefix}/manifests/{k[:2]}/{k}.json", Body=body)
    m = src.manifest(keys[0])
    put_manifest(keys[0], json.dumps(dict(m, chunks=5)).encode())
    put_manifest(keys[1], b'{"a": ' + b"[" * 100_000 + b"]" * 100_000 + b"}")
    m2 = src.manifest(keys[2])
    put_manifest(keys[2], json.dumps(dict(m2, outputs=[dict(m2["outputs"][0], size=m2["outputs"][0]["size"] + 7)])).encode())
    dst = Store(tmp_path / "dst")
    res = within(120, Remote("lab", s3).pull, dst, keys)
    assert sorted(res.refused) == sorted(keys[:3]), res.refused
    assert sorted(res.transferred) == sorted(keys[3:])
    assert all(dst.manifest(k) is None for k in keys[:3])

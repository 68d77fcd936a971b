"""Promise 3 (integrity) and 9 (a vanished blob is a miss): corrupt real entries of a real run,
then `motorlab run` must recompute them (execution counter) and `motorlab verify` must list them."""
from __future__ import annotations

import io
import json

import numpy as np
import pytest

from motorlab.pipeline.store.store import Store


def _main_object(store: Store, key: str) -> tuple[dict, object]:
    m = store.manifest(key)
    o = max(m["outputs"], key=lambda o: o["size"])
    return o, store._obj(o["digest"])


def corrupt(store: Store, key: str, how: str) -> None:
    """Damage ``key``'s largest blob (or its manifest) the way disks and people do."""
    o, path = _main_object(store, key)
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "zero_length":
        path.write_bytes(b"")
    elif how == "bit_flipped":           # same length, one bit off, in the middle
        b = bytearray(data)
        b[len(b) // 2] ^= 0x10
        path.write_bytes(bytes(b))
    elif how == "misnamed":              # a valid, same-size npz with other content under this name
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k].copy() for k in z.files}
        k0 = next(k for k, a in arrays.items() if a.dtype.kind == "f" and a.size)
        arrays[k0].flat[0] += 1.0
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        assert len(buf.getvalue()) == len(data)
        path.write_bytes(buf.getvalue())
    elif how == "dangling":              # manifest whose blob was deleted
        path.unlink()
    elif how == "bad_manifest_json":
        store._man(key).write_text('{"schema": "motorlab.manifest/1", "key": ')
    elif how == "manifest_wrong_key":
        m = json.loads(store._man(key).read_text())
        m["key"] = "0" * 64
        store._man(key).write_text(json.dumps(m))
    else:
        raise ValueError(how)


ALL_KINDS = ["truncated", "zero_length", "bit_flipped", "misnamed", "dangling", "bad_manifest_json",
             "manifest_wrong_key"]
# CI runs the engine path for these; truncated / dangling / bad JSON go through the engine in
# test_verify_lists_every_bad_entry_with_stage_and_reason (and all kinds in benchmarks/soak.py)
KINDS = ["zero_length", "bit_flipped", "misnamed", "manifest_wrong_key"]


@pytest.mark.parametrize("how", KINDS)
def test_corrupt_entry_is_quarantined_and_recomputed_by_the_engine(primed, how):
    ws = primed
    keys = ws.keys("experiment=toy")
    s = Store(ws.store)
    key = keys["train_data"]
    corrupt(s, key, how)
    # a cached hit that nothing reads is not opened (fast reruns); make a consumer need it
    s._man(keys["predictor"]).unlink()
    n0 = len(ws.executions())
    p = ws.run("run", "experiment=toy", "outputs=[predictor]")
    ran = ws.executions()[n0:]
    # recomputed exactly once, nothing upstream (its chunks may share the damaged blob: dedupe)
    assert [k for n, k in ran if n == "train_data"] == [key], ran
    assert {n.split("#")[0] for n, _ in ran} == {"train_data", "predictor"}, ran
    out = p.stdout + p.stderr
    assert "train_data" in out and ("bad" in out or "failed verification" in out), out
    s.check(key, full=True)                           # the recomputed entry is good
    q = list((ws.store / "quarantine").glob(f"{key}.*"))
    assert len(q) == 1 and (q[0] / "reason.txt").read_text().strip()
    # a second run is a pure hit
    n1 = len(ws.executions())
    ws.run("run", "experiment=toy", "outputs=[predictor]")
    assert len(ws.executions()) == n1


def test_strict_mode_fails_instead_of_recomputing(primed):
    ws = primed
    key = ws.keys("experiment=toy")["train_data"]
    corrupt(Store(ws.store), key, "bit_flipped")
    Store(ws.store)._man(ws.keys("experiment=toy")["predictor"]).unlink()
    n0 = len(ws.executions())
    p = ws.run("run", "experiment=toy", "outputs=[predictor]", check=False,
               env=dict(ws.env, MOTORLAB_STRICT="1"))
    assert p.returncode != 0 and key[:12] in p.stderr + p.stdout, p.stderr
    assert len(ws.executions()) == n0


def test_verify_lists_every_bad_entry_with_stage_and_reason(primed):
    ws = primed
    keys = ws.keys("experiment=toy")
    s = Store(ws.store)
    plan = {"train_design": "truncated", "train_data": "bit_flipped", "test_targets": "zero_length",
            "predictor": "dangling", "reaching": "misnamed", "report": "bad_manifest_json"}
    for stage, how in plan.items():
        corrupt(s, keys[stage], how)
    p = ws.run("verify", "--store", str(ws.store), check=False)
    assert p.returncode != 0
    bad = {line.split()[1]: line for line in p.stdout.splitlines() if line.startswith("BAD ")}
    for stage in plan:
        line = bad.get(keys[stage])
        assert line is not None, (stage, p.stdout)
        assert f"stage={stage}" in line, line      # even for an unreadable manifest
    # the only extras are entries sharing a damaged blob (train_data's chunk: dedupe)
    extra = [l for k, l in bad.items() if k not in {keys[s] for s in plan}]
    assert all("stage=train_data#chunk" in l for l in extra), extra
    assert "bytes" in bad[keys["train_design"]] and "digest" in bad[keys["train_data"]]
    assert "missing" in bad[keys["predictor"]] and "JSON" in bad[keys["report"]]
    # --repair quarantines them all; then the store is clean and a run recomputes exactly those
    r = ws.run("verify", "--repair", "--store", str(ws.store), check=False)
    assert r.returncode == 0, r.stdout
    assert len(list((ws.store / "quarantine").iterdir())) == len(bad)
    ws.run("verify", "--store", str(ws.store))
    n0 = len(ws.executions())
    ws.run("run", "experiment=toy")
    assert sorted({n.split("#")[0] for n, _ in ws.executions()[n0:]}) == sorted(plan)
    ws.run("verify", "--store", str(ws.store))


def test_blob_deleted_between_check_and_open_is_a_miss(primed):
    """The engine's check (Store.has) passes, then the blob vanishes before Store.load opens it
    (a concurrent GC): the run recomputes it, no crash."""
    ws = primed
    keys = ws.keys("experiment=toy")
    s = Store(ws.store)
    s._man(keys["reaching"]).unlink()      # reaching must run, so it opens predictor
    n0 = len(ws.executions())
    p = ws.run("run", "experiment=toy", "outputs=[reaching]", inject="delete-between:predictor")
    assert "deleted the blobs of predictor" in p.stderr + p.stdout
    assert sorted(ws.executions()[n0:]) == sorted([("predictor", keys["predictor"]), ("reaching", keys["reaching"])])
    s.check(keys["predictor"], full=True)


def test_first_use_stamp_semantics(primed):
    """Digests are checked on first use; a stamp (size, mtime, inode) then skips re-hashing. An
    in-place rewrite changes mtime -> re-hashed -> caught. `verify` always re-hashes."""
    ws = primed
    s = Store(ws.store)
    key = ws.keys("experiment=toy")["train_data"]
    o, path = _main_object(s, key)
    s.load(key)                                   # stamps
    assert (ws.store / "verified" / o["digest"]).exists()
    corrupt(s, key, "bit_flipped")               # new mtime: the stamp no longer matches
    from motorlab.pipeline.store.store import CorruptEntry

    with pytest.raises(CorruptEntry, match="digest"):
        Store(ws.store).load(key)

"""Independent stages at the same time (``executor.stages``; pipeline/engine/concurrent.py):
the same keys and the same bits as one after another, real overlap, failures named, the
setting in no key. Correctness only: nothing here measures speed."""
from __future__ import annotations

import json
import logging

import numpy as np
import pandas as pd
import pytest

from motorlab.pipeline.engine.engine import Engine, StageFailed
from motorlab.pipeline.engine.graph import Graph
from motorlab.pipeline.store.store import Store
from tests.helpers import env_for, executions, motorlab, plan

M = "tests.engine._conc_stages"

#: two independent branches below one source (a fan-out gathered, a stage with progress, a sharded
#: stage, two ``meet`` stages) and a stage reading all of them
SPEC = {"stages": {
    "src": {"run": f"{M}.source", "with": {"n": 40}},
    "t": {"run": f"{M}.transform", "inputs": {"x": "src"}, "with": {"scale": 1.0},
          "foreach": {"param": "scale", "values": [0.5, 1.0, 2.0], "label": "s"}},
    "g": {"run": f"{M}.combine", "inputs": {"parts": "t"}, "gather": True},
    "c": {"run": f"{M}.counted", "inputs": {"x": "src"}},
    "sh": {"run": f"{M}.doubled", "inputs": {"design": "src"}, "shard": {"input": "design", "size": 10}},
    "ma": {"run": f"{M}.meet", "inputs": {"x": "src"}, "with": {"tag": "a", "others": ["b"]}},
    "mb": {"run": f"{M}.meet", "inputs": {"x": "src"}, "with": {"tag": "b", "others": ["a"]}},
    "all": {"run": f"{M}.total", "inputs": {"a": "ma", "b": "mb", "c": "c", "d": "sh"}},
}}


def _engine(store, stages, spec=SPEC):
    ex = None if stages is None else {"kind": "local", "workers": 2, "stages": stages}
    return Engine(Graph.from_spec(spec), Store(store), executor=ex, seed=7)


def _digests(store: Store, keys: dict[str, str]) -> dict[str, list]:
    out = {}
    for n, k in keys.items():
        m = store.manifest(k)
        assert m is not None, n
        out[n] = [(o["name"], o["format"], o["digest"]) for o in m["outputs"]]
    return out


def test_concurrent_equals_sequential_keys_and_bits(tmp_path, monkeypatch):
    targets = ["g", "all"]
    seq, par = _engine(tmp_path / "seq", 1), _engine(tmp_path / "par", 2)
    out_s = seq.run(targets)   # without stamps: a meet stage run alone would wait 60 s in vain
    monkeypatch.setenv("MOTORLAB_TEST_STAMPS", str(tmp_path))   # the meet stages overlap
    out_p = par.run(targets)
    names = seq.graph.needed(targets)
    keys = {n: seq.key(n) for n in names}
    assert keys == {n: par.key(n) for n in names}
    assert sorted(seq.executed) == sorted(par.executed) == sorted(names)
    # every entry holds the same bytes (the objects are content-addressed)
    assert _digests(seq.store, keys) == _digests(par.store, keys)
    assert out_s.keys() == out_p.keys()
    for t in out_s:
        assert out_s[t] == out_p[t], t
    for n in names:
        a, b = seq.store.load(keys[n]), par.store.load(keys[n])
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), n
    # the same chunk keys for the sharded stage
    assert seq.store.manifest(keys["sh"])["chunks"] == par.store.manifest(keys["sh"])["chunks"]


def test_two_stages_really_overlap(tmp_path, monkeypatch):
    """Each ``meet`` stage waits until the other has started: only concurrent stages see each
    other (run one after another, the first would wait in vain and record nothing)."""
    monkeypatch.setenv("MOTORLAB_TEST_STAMPS", str(tmp_path))
    eng = _engine(tmp_path / "store", 2)
    eng.run(["ma", "mb"], load=False)
    a = json.loads((tmp_path / "a.json").read_text())
    b = json.loads((tmp_path / "b.json").read_text())
    assert "b" in a["saw"] and "a" in b["saw"], (a, b)
    assert a["start"] < b["end"] and b["start"] < a["end"], (a, b)   # the intervals intersect
    assert a["pid"] != b["pid"]


def test_worker_logs_warnings_and_timings_reach_the_main_process(tmp_path, caplog):
    eng = _engine(tmp_path / "store", 2)
    with caplog.at_level(logging.INFO, logger="motorlab"):
        eng.run(["g", "c"], load=False)
    msgs = [r.getMessage() for r in caplog.records]
    hello = [m for m in msgs if m.startswith("counted: hello from process")]
    assert len(hello) == 1
    import os

    assert hello[0] != f"counted: hello from process {os.getpid()}"   # it ran in a worker
    for s in ("0.5", "1.0", "2.0"):
        name = f"t[s={s}]"
        assert any(m == f"{name}: 1 ConvergenceWarning (rerun with -v for the text)" for m in msgs), msgs
        assert sum(m.startswith(f"{name}: computed here in ") for m in msgs) == 1
        assert eng.timings[name]["cached"] is False and eng.timings[name]["compute_s"] >= 0
        m = eng.store.manifest(eng.key(name))
        assert m["timings"]["compute_s"] >= 0 and m["stage"] == name


def test_the_same_key_twice_is_computed_once(tmp_path, caplog):
    """Two stages with one key (as the thesis's parts share their data): one computes, the
    other is 'computed earlier in this run'."""
    spec = {"stages": {
        "s1": {"run": f"{M}.source", "with": {"n": 10}},
        "s2": {"run": f"{M}.source", "with": {"n": 10}},
        "o": {"run": f"{M}.source", "with": {"n": 11}},
    }}
    eng = _engine(tmp_path / "store", 2, spec)
    g = eng.graph
    for n in g.nodes.values():   # same base: same key
        n.base = "s"
    with caplog.at_level(logging.INFO, logger="motorlab"):
        eng.run(["s1", "s2", "o"], load=False)
    assert eng.key("s1") == eng.key("s2")
    assert len([n for n in eng.executed if n in ("s1", "s2")]) == 1
    other = "s2" if "s1" in eng.executed else "s1"
    assert any(r.getMessage().startswith(f"{other}: cached {eng.key(other)[:12]} (computed earlier in this run by ")
               for r in caplog.records)


def test_a_failing_stage_in_a_worker_is_named_and_the_rest_stays_valid(tmp_path, caplog):
    spec = {"stages": {
        "src": {"run": f"{M}.source", "with": {"n": 20}},
        "bad": {"run": f"{M}.boom", "inputs": {"x": "src"}},
        "ok": {"run": f"{M}.transform", "inputs": {"x": "src"}, "with": {"scale": 3.0}},
        "after": {"run": f"{M}.counted", "inputs": {"x": "bad"}},
    }}
    eng = _engine(tmp_path / "store", 2, spec)
    with caplog.at_level(logging.INFO, logger="motorlab"):
        with pytest.raises(StageFailed) as ei:
            eng.run(["after", "ok"], load=False)
    assert ei.value.stage == "bad"
    assert str(ei.value) == "stage bad failed: ValueError: boom in a worker"
    assert "\n" not in str(ei.value)
    assert any(r.getMessage().startswith("bad: 1 UserWarning") for r in caplog.records)
    st = eng.store
    assert not st.has(eng.key("bad")) and not st.has(eng.key("after"))
    committed = [k for k in (eng.key("src"), eng.key("ok")) if st.has(k)]
    assert eng.key("src") in committed
    for k in committed:
        st.check(k, full=True)   # raises if anything is partial or corrupt
    assert not list((st.root / "locks").glob("*.lease")) if (st.root / "locks").is_dir() else True
    # a rerun of what did not fail resumes from the store
    again = _engine(tmp_path / "store", 2, spec)
    again.run(["ok"], load=False)
    assert "src" not in again.executed


def test_the_setting_changes_no_key(tmp_path):
    keys = []
    for stages in (None, 1, 2, "auto", 3):
        eng = _engine(tmp_path / "store", stages)
        keys.append({n: eng.key(n) for n in eng.graph.nodes})
    assert all(k == keys[0] for k in keys[1:])


def test_a_bad_value_is_one_line():
    from motorlab.pipeline.core.errors import ConfigError

    for bad in (0, -1, "two", True, 1.5):
        with pytest.raises(ConfigError, match=r"^executor.stages: expected a positive integer or auto"):
            _engine("/nonexistent-store", bad)


# -- through the CLI ----------------------------------------------------------------------------------
@pytest.fixture()
def ws(tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    return tmp_path, cwd


def test_cli_toy_concurrent_equals_sequential(ws):
    tmp, cwd = ws
    csv, keys = {}, {}
    for stages in ("1", "2"):
        store, counter = tmp / f"store{stages}", tmp / f"counter{stages}"
        env = env_for(store, counter)
        motorlab("run", "experiment=toy", f"executor.stages={stages}", f"hydra.run.dir=out{stages}",
                 env=env, cwd=cwd)
        csv[stages] = pd.read_csv(cwd / f"out{stages}" / "report" / "toy.csv")
        st = plan("experiment=toy", env=env, cwd=cwd)   # one plan: the keys, and everything cached
        keys[stages] = {n: s["key"] for n, s in st.items()}
        assert all(s["status"] == "cached" for s in st.values())
        assert sorted(n for n, _ in executions(counter) if "#chunk" not in n) == sorted(keys[stages])
    assert keys["1"] == keys["2"]
    timing = [c for c in csv["1"].columns if c.endswith("_s") or "time" in c]
    pd.testing.assert_frame_equal(csv["1"].drop(columns=timing), csv["2"].drop(columns=timing))
    # the setting is in no key: the other value plans everything cached
    env = env_for(tmp / "store1")
    assert all(s["status"] == "cached" for s in plan("experiment=toy", "executor.stages=2", env=env, cwd=cwd).values())


def test_auto_runs_a_small_run_in_process_and_a_number_always_uses_workers(tmp_path):
    """``auto`` starts no workers for a run of fewer than AUTO_MIN_STAGES distinct stages (their
    start-up costs more than they save); an explicit number uses them whatever the size."""
    from motorlab.pipeline.engine.concurrent import AUTO_MIN_STAGES

    eng = _engine(tmp_path / "a", "auto")
    todo = list(eng.graph.needed(list(eng.graph.nodes)))
    assert 2 <= len({eng.key(n) for n in todo}) < AUTO_MIN_STAGES
    assert eng._stage_workers(todo) == 1
    assert _engine(tmp_path / "b", 2)._stage_workers(todo) == 2


# -- priority (pipeline YAML; execution-only) ----------------------------------------------------
def test_priority_starts_a_ready_stage_first_and_changes_no_key(tmp_path):
    """Among ready stages a higher ``priority`` goes first, before the longest-chain rank (in a
    cold store every stage counts 1 s: chapter 4's long chains of short stages went before
    chapter 5's selections, the longest work of the first look); it is in no key."""
    from motorlab.pipeline.engine.scheduler import dispatch_order

    eng = _engine(tmp_path / "store", 2)
    todo = list(eng.graph.order)
    rank = {n: 1.0 for n in todo}
    rank["t[s=0.5]"] = 5.0   # a long chain behind it
    plain = dispatch_order(eng, todo, rank)
    assert plain[0] == "t[s=0.5]"
    spec = json.loads(json.dumps(SPEC))
    spec["stages"]["mb"]["priority"] = 2
    spec["stages"]["c"]["priority"] = 1
    hi = _engine(tmp_path / "store", 2, spec)
    first = dispatch_order(hi, todo, rank)
    assert first[:3] == ["mb", "c", "t[s=0.5]"], first
    assert {n: hi.key(n) for n in todo} == {n: eng.key(n) for n in todo}


@pytest.mark.parametrize("bad", ["high", True, None, float("nan"), [1]])
def test_a_bad_priority_is_one_line(bad):
    from motorlab.pipeline.engine.graph import GraphError

    spec = json.loads(json.dumps(SPEC))
    spec["stages"]["c"]["priority"] = bad
    with pytest.raises(GraphError, match=r"^stage 'c': priority must be a number"):
        Graph.from_spec(spec)

"""Promise 9 (GC is safe while a sweep runs) and promise 8's "two sweeps in the same second"."""
from __future__ import annotations

import json
import os
import sys
import time

from motorlab.pipeline.store.store import Store
from tests import forkrun
from tests.helpers import ROOT


def _age(path, seconds: float) -> None:
    t = time.time() - seconds
    for p in path.rglob("*"):
        if p.is_file() and not p.is_symlink():
            os.utime(p, (t, t))


def _popen(ws, *args, inject=None):
    env = dict(ws.env)
    env["PYTHONPATH"] = str(ws.root) + os.pathsep + env.get("PYTHONPATH", "")
    cmd = ["-m", "motorlab.pipeline"] if inject is None else [str(ROOT / "tests" / "reliability" / "_inject.py"), inject]
    # a separate process, forked from the warm interpreter (tests/forkrun.py), beside the test
    return forkrun.start([sys.executable, *cmd, *args], cwd=ws.cwd, env=env, timeout=600)


def test_gc_during_a_running_sweep_keeps_what_the_sweep_uses(primed):
    """The cache is two days old and no run record is recent (gc --keep-days 0): only what the
    running sweep uses protects its upstream entries. GC runs over and over while the sweep runs;
    the sweep must never recompute its shared upstream and every entry it lists must verify."""
    ws = primed
    _age(ws.store, 2 * 86400)
    gate = ws.tmp / "gate"
    gate.mkdir()
    # the first job checks its hits, then is held before it opens any of them: GC runs in that
    # window, when nothing of this sweep is committed yet (no recent manifest protects them)
    sweep = _popen(ws, "run", "-m", "experiment=toy", "learner=knn,rf", "scale.n_test=40,50,60",
                   inject=f"hold-first-load:{gate}")
    deadline = time.time() + 120
    while not (gate / "held").exists() and sweep.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    assert (gate / "held").exists(), sweep.communicate()
    gcs = [ws.run("gc", "--yes", "--keep-days", "0", "--store", str(ws.store)).stdout.strip()]
    (gate / "release").touch()
    while sweep.poll() is None:
        g = ws.run("gc", "--yes", "--keep-days", "0", "--store", str(ws.store))
        gcs.append(g.stdout.strip())
    out, err = sweep.communicate()
    assert sweep.returncode == 0, err
    assert gcs, "the sweep ended before GC could run"
    assert not gcs[0].startswith("removed 0 "), gcs[0]   # GC did delete the unused old entries
    ran = [n.split("#")[0] for n, _ in ws.executions()]
    assert "train_data" not in ran and "train_design" not in ran, (ran, gcs)
    # every entry the sweep's jobs name is still there and verifies
    s = Store(ws.store)
    recs = [json.loads(p.read_text()) for p in (ws.store / "sweeps").rglob("*.json")]
    assert len(recs) == 6 and all(r["status"] == "ok" for r in recs)
    for r in recs:
        for stage, key in r["keys"].items():
            s.check(key, full=True)
    # and a GC after the sweep keeps them too (they are recent now)
    ws.run("gc", "--yes", "--keep-days", "0", "--store", str(ws.store))
    for r in recs:
        for key in r["keys"].values():
            s.check(key, full=True)
    print(f"{len(gcs)} gc runs during the sweep; last: {gcs[-1]}")


def test_two_sweeps_started_in_the_same_second_get_distinct_dirs(ws):
    same_second = False
    for attempt in range(3):
        before = set((ws.cwd / "multirun").glob("[0-9]*/*")) if (ws.cwd / "multirun").exists() else set()
        a = _popen(ws, "run", "-m", "experiment=toy", "outputs=[train_design]", "seed=0,1")
        b = _popen(ws, "run", "-m", "experiment=toy", "outputs=[train_design]", "seed=0,1")
        for p in (a, b):
            out, err = p.communicate(timeout=300)
            assert p.returncode == 0, err
        dirs = sorted(set((ws.cwd / "multirun").glob("[0-9]*/*")) - before)
        assert len(dirs) == 2, dirs
        for d in dirs:   # each sweep has its own job dirs and its own table
            assert {p.name for p in d.iterdir()} >= {"0", "1"}
        same_second = dirs[0].name[:8] == dirs[1].name[:8]
        if same_second:
            break
    print("same second:", same_second, [d.name for d in dirs])

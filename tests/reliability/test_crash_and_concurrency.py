"""Promises 1 and 2: atomic commit under SIGKILL, idempotent concurrent writers (real processes)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from tests import forkrun
from tests.reliability.harness import kill_loop, writers

CI_KILLS = 20
#: the default run's kill loop (each kill is a fresh interpreter); the CI_KILLS loop is ``slow``
#: (CI's second step, .ci/run), and benchmarks/soak.py does 200
QUICK_KILLS = 8


@pytest.mark.parametrize("kills", [pytest.param(QUICK_KILLS, id="quick"),
                                   pytest.param(CI_KILLS, id="full", marks=[pytest.mark.slow, pytest.mark.full])])
def test_sigkill_at_random_points_of_commits(tmp_path, kills):
    stats = kill_loop(tmp_path / "store", kills, seed=int(os.environ.get("MOTORLAB_SOAK_SEED", "0")))
    print("kill loop:", stats)
    assert stats["kills"] >= kills
    assert stats["partial_reads"] == 0
    assert stats["entries_after_rerun"] == 6
    # the kills landed inside the protocol, not only between commits
    assert sum(v for k, v in stats["phases"].items() if k != "between commits") > 0, stats


def test_sigkill_a_real_run_then_rerun(ws):
    """Kill `motorlab run` at random moments; every manifest left verifies; a rerun finishes,
    recomputes only what is missing and leaves no temp files."""
    import random

    from motorlab.pipeline.store.store import Store

    rnd = random.Random(3)
    env = dict(ws.env)
    env["PYTHONPATH"] = str(ws.root) + os.pathsep + env.get("PYTHONPATH", "")
    for _ in range(3):
        p = subprocess.Popen([sys.executable, "-m", "motorlab.pipeline", "run", "experiment=toy"], cwd=ws.cwd, env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rnd.uniform(1.5, 3.0))
        if p.poll() is None:
            os.kill(p.pid, signal.SIGKILL)
        p.wait()
        s = Store(ws.store)
        for key in s.keys():
            s.check(key, full=True)   # never a partial entry
    committed_before = set(Store(ws.store).keys()) if ws.store.exists() else set()
    n_before = len(ws.executions())
    ws.run("run", "experiment=toy")
    rerun = ws.executions()[n_before:]
    assert not {k for _, k in rerun} & committed_before, "a committed stage was recomputed"
    assert not list((ws.store / "tmp").iterdir())
    v = ws.run("verify", "--store", str(ws.store))
    assert "0 bad" in v.stdout and "0 temp leftover" in v.stdout, v.stdout


@pytest.mark.parametrize("n, locks", [(2, True), (8, True), (16, False)])
def test_concurrent_writers_of_one_key(tmp_path, n, locks):
    r = writers(tmp_path / "store", n, 1, locks=locks, gate=tmp_path / "gate")
    print(r)
    assert r["entries"] == 1
    if locks:
        assert r["executions"] < n or n == 2  # leases avoid (most) duplicate work


def test_concurrent_cli_runs_without_locks(ws):
    """Three `motorlab run` of the same stages at once with locking disabled: one entry per
    key, all verify, identical bytes for every reader."""
    env = dict(ws.env, MOTORLAB_NO_LOCKS="1")
    env["PYTHONPATH"] = str(ws.root) + os.pathsep + env.get("PYTHONPATH", "")
    cwds = []
    procs = []
    for i in range(3):
        c = ws.tmp / f"cwd{i}"
        c.mkdir()
        cwds.append(c)
        # at once: each a fork of the warm interpreter (tests/forkrun.py), a separate process
        procs.append(forkrun.start([sys.executable, "-m", "motorlab.pipeline", "run", "experiment=toy",
                                    "outputs=[train_data]"], cwd=c, env=env, timeout=300))
    for p in procs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    from motorlab.pipeline.store.store import Store

    s = Store(ws.store)
    keys = list(s.keys())
    assert len(keys) == len(set(keys))
    for k in keys:
        s.check(k, full=True)
    import hashlib

    assert {n.split("#")[0] for n, _ in ws.executions()} == {"train_design", "design_range", "train_data"}
    for k in keys:   # every reader gets identical bytes
        objs = [o["digest"] for o in s.manifest(k)["outputs"]]
        assert all(hashlib.sha256(s._obj(d).read_bytes()).hexdigest() == d for d in objs)
    assert not list((ws.store / "tmp").iterdir())


@pytest.mark.slow
def test_soak():
    """The full soak (benchmarks/soak.py): 200 kills, 16 writers x 20 rounds, all corruptions."""
    sys.path.insert(0, str(__import__("tests.helpers", fromlist=["ROOT"]).ROOT / "benchmarks"))
    import soak

    assert soak.main([]) == 0

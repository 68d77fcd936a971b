"""Issue 15 defect 5 / "no orphans": killing `motorlab run` however it dies leaves no worker
process alive. A real run with a sharded stage on the local executor (2 worker processes and
multiprocessing's resource tracker), a real signal to the parent only, then a count of the
processes it had started that are still alive (target 0)."""
from __future__ import annotations

import random
import signal

import pytest

from tests.reliability.harness import run_and_kill

ARGS = ["run", "experiment=toy", "scale.n_train=40000", "scale.chunk=5000", "executor.workers=2"]


@pytest.mark.parametrize("sig,seed", [(signal.SIGKILL, 0), (signal.SIGKILL, 1), (signal.SIGINT, 2)],
                         ids=["SIGKILL-a", "SIGKILL-b", "SIGINT"])
def test_no_orphans_when_the_parent_dies(ws, sig, seed):
    delay = random.Random(seed).uniform(0.0, 1.5)   # a random moment while chunks are in flight
    r = run_and_kill(ARGS, ws.env | {"PYTHONPATH": str(ws.root)}, ws.cwd, sig=sig, delay=delay, grace=10.0)
    assert not r["finished_before_signal"], r
    assert r["workers"] >= 2, r
    assert r["leftover"] == 0, r
    # the store is still consistent: nothing partial, a rerun completes from what was committed
    v = ws.run("verify", "--store", str(ws.store))
    assert " 0 bad" in v.stdout, v.stdout
    print(r)

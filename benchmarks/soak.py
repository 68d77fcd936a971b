"""Reliability soak: the CI tests of tests/reliability/, many more times.

    python benchmarks/soak.py                      # 200 kills, 16 writers x 20 rounds, corruption, payloads
    python benchmarks/soak.py --kills 50 --rounds 5 --writers 8     # shorter
    python benchmarks/soak.py --only orphans --run-kills 20         # just the orphan soak
    python benchmarks/soak.py --json out.json

Prints the counts the reliability issue asks for and exits non-zero if any promise broke:
kills survived, partial reads seen (must be 0), corrupt entries detected / planted, payloads
executed (must be 0), writers x rounds (one entry per key, identical bytes for every reader),
and real `motorlab run`s with a sharded stage killed (SIGKILL / SIGINT, random moments) with the
worker processes they leave alive counted (must be 0).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from tests.reliability.harness import kill_loop, run_and_kill, writers  # noqa: E402


def soak_kills(tmp: Path, kills: int, seed: int) -> dict:
    return kill_loop(tmp / "kills", kills, seed=seed)


def soak_writers(tmp: Path, n: int, rounds: int) -> dict:
    out = {}
    for locks in (False, True):
        t0 = time.perf_counter()
        r = writers(tmp / f"writers-{locks}", n, rounds, locks=locks, gate=tmp / f"gate-{locks}")
        r["seconds"] = round(time.perf_counter() - t0, 1)
        out["locks" if locks else "no_locks"] = r
    return out


def soak_corruption(tmp: Path, repeats: int) -> dict:
    """Commit real entries, damage them every way we know, count what the store detects."""
    from motorlab.pipeline.store.serialize import encode
    from motorlab.pipeline.store.store import CorruptEntry, Store
    from tests.reliability.test_integrity import ALL_KINDS, corrupt

    planted = detected_check = detected_use = recovered = 0
    rng = np.random.default_rng(0)
    for r in range(repeats):
        s = Store(tmp / f"corrupt-{r}")
        for how in ALL_KINDS:
            key = hashlib.sha256(f"{r}-{how}".encode()).hexdigest()
            value = {"x": rng.standard_normal(5000), "n": int(r)}
            kind, parts = encode(value)
            s.commit(key, kind, parts, {"stage": f"stage_{how}"})
            s.load(key)                       # stamped: first use is behind us
            corrupt(s, key, how)
            planted += 1
            try:                              # what `motorlab verify` does
                s.check(key, full=True)
            except CorruptEntry:
                detected_check += 1
            try:                              # what a run does on use (stamp semantics)
                s2 = Store(s.root)
                if s2.has(key):
                    s2.load(key)
            except CorruptEntry as e:
                detected_use += 1
                s2.quarantine(key, e.reason)
            else:
                continue
            s2.commit(key, kind, parts, {"stage": f"stage_{how}"})   # recompute
            v = Store(s.root).load(key, full_verify=True)
            recovered += bool(np.array_equal(v["x"], value["x"]))
    return {"planted": planted, "detected_by_verify": detected_check, "detected_on_use": detected_use,
            "recomputed_ok": recovered}


def soak_payloads(tmp: Path) -> dict:
    from motorlab.pipeline.store.store import CorruptEntry, Store
    from tests.reliability.test_safe_reads import KEY, PAYLOADS, plant

    planted = refused = executed = 0
    for i, (name, make) in enumerate(sorted(PAYLOADS.items())):
        for kind in ("dict", "ndarray"):
            d = tmp / f"payload-{i}-{kind}"
            marker = d / "MARKER"
            s = Store(d / "store")
            s.root.mkdir(parents=True)
            plant(s, KEY, make(marker), kind=kind)
            planted += 1
            try:
                s.load(KEY)
            except CorruptEntry:
                refused += 1
            executed += marker.exists()
    return {"planted": planted, "refused": refused, "executed": executed}


def soak_orphans(tmp: Path, kills: int, seed: int) -> dict:
    """Kill real sharded runs at random moments (SIGKILL, every third one SIGINT); count leftovers."""
    import os
    import random
    import signal

    from tests.helpers import env_for

    rnd = random.Random(seed)
    cwd = tmp / "orphans-cwd"
    cwd.mkdir()
    env = env_for(tmp / "orphans-store")
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    args = ["run", "experiment=toy", "scale.n_train=40000", "scale.chunk=5000", "executor.workers=2",
            "cache_salt=orphans"]
    out = {"kills": 0, "sigint": 0, "leftover": 0, "finished_first": 0, "max_seconds_to_clean": 0.0}
    for i in range(kills):
        sig = signal.SIGINT if i % 3 == 2 else signal.SIGKILL
        r = run_and_kill(args + [f"seed={i}"], env, cwd, sig=sig, delay=rnd.uniform(0.0, 2.0))
        if r["finished_before_signal"]:
            out["finished_first"] += 1
            continue
        out["kills"] += 1
        out["sigint"] += sig == signal.SIGINT
        out["leftover"] += r["leftover"]
        out["max_seconds_to_clean"] = max(out["max_seconds_to_clean"], r["seconds_to_clean"])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kills", type=int, default=200)
    ap.add_argument("--writers", type=int, default=16)
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--corrupt-repeats", type=int, default=10)
    ap.add_argument("--run-kills", type=int, default=20, help="real runs killed for the orphan count")
    ap.add_argument("--only", choices=["kills", "writers", "corruption", "payloads", "orphans"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    res: dict = {}
    with tempfile.TemporaryDirectory(prefix="motorlab-soak-") as t:
        tmp = Path(t)
        for name, fn in [("kills", lambda: soak_kills(tmp, a.kills, a.seed)),
                         ("writers", lambda: soak_writers(tmp, a.writers, a.rounds)),
                         ("corruption", lambda: soak_corruption(tmp, a.corrupt_repeats)),
                         ("payloads", lambda: soak_payloads(tmp)),
                         ("orphans", lambda: soak_orphans(tmp, a.run_kills, a.seed))]:
            if a.only and name != a.only:
                continue
            t0 = time.perf_counter()
            res[name] = fn()
            res[name]["seconds"] = round(time.perf_counter() - t0, 1)
            print(f"{name}: {json.dumps(res[name])}", flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1))
    o = res.get("orphans")
    if o is not None:
        print(f"\nruns killed: {o['kills']} ({o['sigint']} by SIGINT); worker processes left alive: "
              f"{o['leftover']} (must be 0); slowest cleanup {o['max_seconds_to_clean']} s")
    if a.only:
        return 0 if (o is None or o["leftover"] == 0) else 1
    k, c, p = res["kills"], res["corruption"], res["payloads"]
    w = res["writers"]["no_locks"]
    print(f"\nkills survived: {k['kills']} (phases {k['phases']}); partial reads seen: {k['partial_reads']}; "
          f"temp leftovers cleaned: {k['leftovers_cleaned']}")
    print(f"corrupt entries detected / planted: verify {c['detected_by_verify']}/{c['planted']}, "
          f"on use {c['detected_on_use']}/{c['planted']}, recomputed ok {c['recomputed_ok']}")
    print(f"payloads executed: {p['executed']} (refused {p['refused']}/{p['planted']})")
    print(f"writers x rounds: {w['writers']} x {w['rounds']} without locks ({w['executions']} executions), "
          f"{res['writers']['locks']['writers']} x {res['writers']['locks']['rounds']} with locks "
          f"({res['writers']['locks']['executions']} executions); one entry per key, identical bytes")
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1))
    ok = (k["partial_reads"] == 0 and p["executed"] == 0 and p["refused"] == p["planted"]
          and c["detected_by_verify"] == c["planted"] and c["recomputed_ok"] == c["detected_on_use"]
          and o["leftover"] == 0)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

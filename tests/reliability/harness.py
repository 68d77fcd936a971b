"""Reliability harness shared by tests/reliability and benchmarks/soak.py.

Everything here drives *real processes on real files*: children are started with
``subprocess.Popen`` and killed with SIGKILL (the concurrent writers, which are never killed,
are forks of tests/forkrun.py's warm interpreter); the parent only looks at the store afterwards.
"""
from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent

#: config groups the toy experiment needs; written into an overlay if the checkout lacks them
OVERLAY = {
    "design/uniform.yaml": "kind: uniform\n",
    "learner/knn.yaml": "_target_: sklearn.neighbors.KNeighborsRegressor\nn_neighbors: 5\n",
    "learner/rf.yaml": "_target_: sklearn.ensemble.RandomForestRegressor\nn_estimators: 10\n",
}


def complete_conf(conf: Path) -> Path:
    """Add the toy experiment's config groups to ``conf`` where they are missing."""
    for rel, text in OVERLAY.items():
        p = conf / rel
        if not p.exists():
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(text)
    return conf


def child_env(extra: dict[str, str] | None = None, root: Path = ROOT) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
    env["MOTORLAB_PROGRESS"] = "0"
    env.update(extra or {})
    return env


def tree_snapshot(path: Path) -> dict[str, tuple]:
    """{relative path: (kind, size, sha256 or link target)} of everything under ``path``."""
    out: dict[str, tuple] = {}
    if not os.path.lexists(path):
        return out
    for dirpath, dirnames, filenames in os.walk(path, followlinks=False):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(path))
            st = os.lstat(p)
            if os.path.islink(p):
                out[rel] = ("link", os.readlink(p))
            elif p.is_dir():
                out[rel] = ("dir",)
            else:
                out[rel] = ("file", st.st_size, hashlib.sha256(p.read_bytes()).hexdigest())
    return out


# -- SIGKILL during commits ----------------------------------------------------------------------
COMMIT_CHILD = r"""
import hashlib, json, os, sys, time
import numpy as np
from motorlab.pipeline.store.serialize import encode
from motorlab.pipeline.store.store import Store

root, pool, mb = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
store = Store(root)
store.clean_tmp()          # what a rerun does first
n = int(mb * (1 << 20) / 8)
key = lambda i: hashlib.sha256(f"kill-{i}".encode()).hexdigest()
todo = [i for i in range(pool) if store.manifest(key(i)) is None]
encoded = {}
for i in todo[:3]:         # encode up front: the kill should land inside commit(), not in numpy
    rng = np.random.default_rng(i)
    encoded[i] = encode({"x": rng.standard_normal(n), "y": rng.integers(0, 9, size=n // 4), "meta": {"i": i, "n": n}})
print("ready", flush=True)
for i in todo:
    if i not in encoded:
        rng = np.random.default_rng(i)
        encoded[i] = encode({"x": rng.standard_normal(n), "y": rng.integers(0, 9, size=n // 4), "meta": {"i": i, "n": n}})
    kind, parts = encoded.pop(i)
    store.commit(key(i), kind, parts, {"stage": f"kill_{i}", "i": i})
print("done", flush=True)
"""


def expected_kill_value(i: int, mb: float):
    import numpy as np

    n = int(mb * (1 << 20) / 8)
    rng = np.random.default_rng(i)
    return {"x": rng.standard_normal(n), "y": rng.integers(0, 9, size=n // 4), "meta": {"i": i, "n": n}}


def _phase(store_root: Path) -> str:
    tmp = store_root / "tmp"
    dirs = [p for p in tmp.iterdir() if p.is_dir()] if tmp.is_dir() else []
    if not dirs:
        return "between commits"
    names = {f.name for d in dirs for f in d.iterdir()}
    if "manifest.json" in names:
        return "manifest written, not linked"
    if names:
        return "staging objects"
    return "temp dir created"


def check_store_readable(store_root: Path, mb: float) -> tuple[int, int]:
    """Load every committed key fully verified; returns (entries ok, partial/bad reads)."""
    import numpy as np

    from motorlab.pipeline.store.store import CorruptEntry, Store

    s = Store(store_root)
    ok = bad = 0
    for key in list(s.keys()):
        try:
            m = s.manifest(key)
            v = s.load(key, full_verify=True)
            exp = expected_kill_value(int(m["i"]), mb)
            same = (np.array_equal(v["x"], exp["x"]) and np.array_equal(v["y"], exp["y"])
                    and v["meta"] == exp["meta"])
            ok += same
            bad += not same
        except (CorruptEntry, KeyError, ValueError) as e:
            print(f"partial read of {key[:12]}: {e}", file=sys.stderr)
            bad += 1
    return ok, bad


def kill_loop(store_root: Path, kills: int, *, pool: int = 6, mb: float = 2.0, max_delay: float = 0.25,
              seed: int = 0) -> dict:
    """Start a committing child, SIGKILL it after a random delay, check the store; repeat.

    Returns counts: kills, partial_reads (must be 0), leftovers_cleaned, phases, entries."""
    from motorlab.pipeline.store.store import Store

    rnd = random.Random(seed)
    store_root = Path(store_root)
    stats = {"kills": 0, "partial_reads": 0, "leftovers_cleaned": 0, "phases": Counter(),
             "restarts_after_done": 0}
    env = child_env()
    while stats["kills"] < kills:
        p = subprocess.Popen([sys.executable, "-c", COMMIT_CHILD, str(store_root), str(pool), str(mb)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
        line = p.stdout.readline()
        if line.strip() != "ready":
            p.kill()
            raise RuntimeError(f"commit child did not start: {line!r} {p.stderr.read()}")
        time.sleep(rnd.uniform(0.0, max_delay))
        if p.poll() is None:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
            stats["kills"] += 1
            stats["phases"][_phase(store_root)] += 1
        else:
            p.wait()
            # the pool is complete: start over with an empty store so kills keep landing mid-commit
            stats["restarts_after_done"] += 1
        p.stdout.close()
        p.stderr.close()
        ok, bad = check_store_readable(store_root, mb)
        stats["partial_reads"] += bad
        stats["leftovers_cleaned"] += Store(store_root).clean_tmp()
        tmp = store_root / "tmp"
        assert not tmp.is_dir() or not any(tmp.iterdir()), list(tmp.iterdir())
        if ok == pool:
            import shutil

            shutil.rmtree(store_root)
    # a final rerun completes the pool: recomputes whatever the kills lost
    p = subprocess.run([sys.executable, "-c", COMMIT_CHILD, str(store_root), str(pool), str(mb)],
                       capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    ok, bad = check_store_readable(store_root, mb)
    stats["partial_reads"] += bad
    stats["entries_after_rerun"] = ok
    stats["phases"] = dict(stats["phases"])
    return stats


# -- concurrent writers of one key ---------------------------------------------------------------
WRITER_CHILD = r"""
import hashlib, json, os, sys, time
from pathlib import Path
import numpy as np
from motorlab.pipeline.engine.engine import Engine
from motorlab.pipeline.engine.graph import Graph
from motorlab.pipeline.store.store import Store

root, rounds, gate, me = sys.argv[1], int(sys.argv[2]), Path(sys.argv[3]), sys.argv[4]


def tell(name, text=""):   # a file appears whole (renamed into place): the parent polls for it
    tmp = gate / f".{name}.tmp"
    tmp.write_text(text)
    os.replace(tmp, gate / name)


tell(f"ready-{me}")
for r in range(rounds):
    go = gate / f"go-{r}"
    while not go.exists():
        time.sleep(0.001)
    g = Graph.from_spec({"stages": {"d": {"run": "motorlab.stages.design.sample",
                                          "with": {"kind": "uniform", "n": 20000, "dim": 6}}}})
    e = Engine(g, Store(root), seed=r)
    v = e.run(["d"])["d"]
    key = e.key("d")
    man = (Path(root) / "manifests" / key[:2] / f"{key}.json").read_bytes()
    # a fresh reader sees the same bytes
    v2 = Store(root).load(key, full_verify=True)
    assert np.array_equal(v, v2)
    tell(f"result-{r}-{me}", json.dumps({"round": r, "key": key,
         "value": hashlib.sha256(np.ascontiguousarray(v).tobytes()).hexdigest(),
         "manifest": hashlib.sha256(man).hexdigest(), "executed": e.executed}))
"""


def _await(files: list[Path], procs: list, timeout: float = 300) -> None:
    """Wait until every file of ``files`` (one per writer of ``procs``) exists; a writer that
    ended before writing its file fails the wait."""
    deadline = time.time() + timeout
    while not all(f.exists() for f in files):
        for i, (f, p) in enumerate(zip(files, procs)):
            if not f.exists() and p.poll() is not None:
                raise AssertionError(f"writer {i} ended early: exit {p.returncode}\n{p.communicate()[1]}")
        if time.time() > deadline:
            raise AssertionError(f"writers timed out waiting for {[f.name for f in files if not f.exists()]}")
        time.sleep(0.002)


def writers(store_root: Path, n: int, rounds: int, *, locks: bool, gate: Path) -> dict:
    """``n`` processes compute the same key at once (per round); returns counts and checks.

    The writers are separate processes started together; each is a fork of the warm interpreter
    of tests/forkrun.py (its own pid, environment and file descriptors; only the third-party
    libraries are already imported, as ``stages/design.py`` would import them), so that 16 of them
    do not each spend seconds importing scikit-learn and SciPy before they race. They signal
    readiness and per-round results through files in ``gate`` (renamed into place)."""
    from motorlab.pipeline.store.store import Store
    from tests import forkrun

    gate.mkdir(parents=True, exist_ok=True)
    script = gate / "writer_child.py"
    script.write_text(WRITER_CHILD)
    env = child_env({} if locks else {"MOTORLAB_NO_LOCKS": "1"})
    procs = [forkrun.start([sys.executable, str(script), str(store_root), str(rounds), str(gate), str(i)],
                           env=env, timeout=600) for i in range(n)]
    _await([gate / f"ready-{i}" for i in range(n)], procs)
    results: list[list[dict]] = [[] for _ in range(rounds)]
    for r in range(rounds):
        (gate / f"go-{r}").touch()
        files = [gate / f"result-{r}-{i}" for i in range(n)]
        _await(files, procs)
        results[r] = [json.loads(f.read_text()) for f in files]
    for p in procs:
        assert p.wait(timeout=120) == 0, p.communicate()[1]
    s = Store(store_root)
    executed = 0
    for r, res in enumerate(results):
        keys = {x["key"] for x in res}
        assert len(keys) == 1, keys
        key = keys.pop()
        assert len({x["value"] for x in res}) == 1, "readers saw different values"
        assert len({x["manifest"] for x in res}) == 1, "readers saw different manifests"
        assert len(list((store_root / "manifests" / key[:2]).glob(f"{key}*"))) == 1
        s.check(key, full=True)
        executed += sum(len(x["executed"]) for x in res)
    tmp = store_root / "tmp"
    leftovers = [p for p in tmp.iterdir()] if tmp.is_dir() else []
    assert not leftovers, leftovers
    return {"writers": n, "rounds": rounds, "locks": locks, "executions": executed,
            "entries": len(list(s.keys()))}


# -- orphan-free termination ------------------------------------------------------------------------
def _proc_stat(pid: int) -> tuple[str, int] | None:
    """(state, ppid) of a process, or None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            rest = f.read().rsplit(")", 1)[1].split()
        return rest[0], int(rest[1])
    except (OSError, IndexError, ValueError):
        return None


def descendants(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            st = _proc_stat(int(d))
            if st is not None:
                children.setdefault(st[1], []).append(int(d))
    out: set[int] = set()
    todo = [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def alive(pid: int) -> bool:
    st = _proc_stat(pid)
    return st is not None and st[0] not in ("Z", "X")


def run_and_kill(args: list[str], env: dict[str, str], cwd: Path, *, sig: int = signal.SIGKILL,
                 min_workers: int = 2, delay: float = 0.0, grace: float = 10.0) -> dict:
    """Start ``python -m motorlab.pipeline *args``, wait until it has ``min_workers`` descendants, wait
    ``delay`` more seconds, send ``sig`` to it (the parent only), and count how many of the
    processes it had started are still alive ``grace`` seconds later (they are then killed so a
    failing check leaves nothing behind). Returns {"workers", "leftover", "seconds_to_clean"}."""
    p = subprocess.Popen([sys.executable, "-m", "motorlab.pipeline", *args], cwd=cwd, env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    seen: set[int] = set()
    t0 = time.time()
    try:
        while time.time() - t0 < 120 and p.poll() is None:
            seen |= descendants(p.pid)
            if len([q for q in seen if alive(q)]) >= min_workers:
                break
            time.sleep(0.05)
        end = time.time() + delay
        while time.time() < end and p.poll() is None:
            seen |= descendants(p.pid)
            time.sleep(0.05)
        seen |= descendants(p.pid)
        finished_first = p.poll() is not None
        if not finished_first:
            os.kill(p.pid, sig)
        p.wait(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        p.stderr.close()
    t_kill = time.time()
    left = [q for q in seen if alive(q)]
    while left and time.time() - t_kill < grace:
        time.sleep(0.1)
        left = [q for q in seen if alive(q)]
    cleaned = time.time() - t_kill
    for q in left:              # leave nothing behind, whatever the verdict
        try:
            os.kill(q, signal.SIGKILL)
        except OSError:
            pass
    return {"workers": len(seen), "leftover": len(left), "seconds_to_clean": round(cleaned, 2),
            "finished_before_signal": finished_first, "returncode": p.returncode}

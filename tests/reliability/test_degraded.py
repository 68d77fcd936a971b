"""Promise 6: loud degraded modes — a read-only store and a full disk, with real mounts.

Tests run as root, and root ignores permission bits (chmod -R a-w blocks nothing), so the
read-only store is a *read-only bind mount* of a real store, and the full disk is a small
*tmpfs*. Where mounting is not allowed (an unprivileged container) the same tests inject the
kernel's error instead (EROFS / ENOSPC, see _inject.py) and say so in the test output.
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from motorlab.pipeline.store.store import Store
from tests.reliability.harness import tree_snapshot


def _mount(*args: str) -> bool:
    if os.environ.get("MOTORLAB_TEST_NO_MOUNT") == "1":   # exercise the injected-error fallback
        return False
    try:
        return subprocess.run(["mount", *args], capture_output=True, timeout=30).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def _umount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True, timeout=30)


@pytest.fixture()
def readonly_store(primed):
    """(ws, env for the read-only store, how) — a ro bind mount of a primed store if possible."""
    ws = primed
    ro = ws.tmp / "ro"
    ro.mkdir()
    if _mount("--bind", str(ws.store), str(ro)) and _mount("-o", "remount,ro,bind", str(ro)):
        try:
            yield ws, dict(ws.env, MOTORLAB_STORE=str(ro)), None
        finally:
            _umount(ro)
    else:
        _umount(ro)
        print("mount not permitted: injecting EROFS instead")
        yield ws, ws.env, "erofs"


def test_readonly_store_serves_hits_computes_misses_writes_nothing(readonly_store):
    ws, env, inject = readonly_store
    before = tree_snapshot(ws.store)
    # hits are served, nothing executes
    ws.run("run", "experiment=toy", env=env, inject=inject)
    assert not ws.executions(), ws.executions()          # counter: no stage ran
    # misses are computed, not cached, with a loud warning
    p = ws.run("run", "experiment=toy", "learner=rf", env=env, inject=inject)
    out = p.stdout + p.stderr
    ran = {n for n, _ in ws.executions()}
    assert {"predictor", "reaching", "report"} <= ran and "train_data" not in ran, ran
    assert "read-only" in out and "not cached" in out, out
    assert next(ws.cwd.glob("outputs/*/*/report/toy.csv")).exists()
    assert tree_snapshot(ws.store) == before, "the read-only store changed"
    # strict flag: fail instead of computing uncached
    p = ws.run("run", "experiment=toy", "learner=rf", env=dict(env, MOTORLAB_READONLY="fail"),
               inject=inject, check=False)
    assert p.returncode != 0
    assert "read-only" in p.stdout + p.stderr
    assert tree_snapshot(ws.store) == before


def test_readonly_root_cannot_be_faked_by_chmod(tmp_path):
    """Why the bind mount: as root, a chmod -R a-w store is still writable."""
    if os.geteuid() != 0:
        pytest.skip("only meaningful as root")
    s = tmp_path / "s"
    s.mkdir()
    os.chmod(s, 0o555)
    try:
        assert Store(s).writable  # root writes anyway: permissions are no test of read-only mode
    finally:
        os.chmod(s, 0o755)


@pytest.fixture()
def small_disk(ws):
    """(store path, free-space filler or None, inject) — a 3 MB tmpfs if mounting is allowed."""
    mnt = ws.tmp / "disk"
    mnt.mkdir()
    if _mount("-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mnt)):
        try:
            yield mnt / "store", mnt / "filler", None
        finally:
            _umount(mnt)
    else:
        print("mount not permitted: injecting ENOSPC instead")
        yield mnt / "store", None, "enospc:train_data"


def test_disk_full(ws, small_disk):
    store, filler, inject = small_disk
    env = dict(ws.env, MOTORLAB_STORE=str(store))
    # the config groups and run dirs live elsewhere; the store's disk is nearly full
    ws.run("run", "experiment=toy", "outputs=[train_design]", env=env)
    if filler is not None:
        st = os.statvfs(store)
        free = st.f_bavail * st.f_frsize
        with open(filler, "wb") as f:
            f.write(b"\0" * max(0, free - 64 * 1024))   # leave 64 kB: train_data's npz is bigger
    p = ws.run("run", "experiment=toy", env=env, inject=inject)
    out = p.stdout + p.stderr
    assert "disk full" in out, out
    line = next(l for l in out.splitlines() if "disk full" in l)
    assert "train_data" in line and str(store) in line, line
    # no temp left behind, no partial entry, the rest of the store verifies
    assert not list((store / "tmp").iterdir())
    s = Store(store)
    for k in s.keys():
        s.check(k, full=True)
    assert ws.run("verify", "--store", str(store), env=env).returncode == 0
    # space comes back: the store is usable, the failed stages are cached now
    if filler is not None:
        filler.unlink()
    ws.counter.joinpath("executions.log").unlink()
    ws.run("run", "experiment=toy", env=env)
    assert "train_data" in {n for n, _ in ws.executions()}
    ws.counter.joinpath("executions.log").unlink()
    ws.run("run", "experiment=toy", env=env)
    assert not ws.executions()
    v = ws.run("verify", "--store", str(store), env=env)
    assert "0 bad" in v.stdout and "0 temp leftover" in v.stdout

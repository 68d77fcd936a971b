"""Fixtures for the reliability suite: a temp store, counter, cwd and a complete toy config."""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

from tests import forkrun
from tests.helpers import copy_checkout, env_for
from tests.reliability.harness import complete_conf


@pytest.fixture(scope="session")
def checkout(tmp_path_factory) -> Path:
    """A snapshot of the checkout (code + conf) taken once per session, so that keys stay put
    while colleagues edit the working tree; missing toy config groups are filled in."""
    co = copy_checkout(tmp_path_factory.mktemp("checkout") / "motorlab")
    complete_conf(co / "conf")
    return co


@pytest.fixture(scope="session")
def conf_dir(checkout) -> Path:
    return checkout / "conf"


class WS:
    def __init__(self, tmp: Path, conf: Path):
        self.tmp = tmp
        self.store, self.counter, self.cwd = tmp / "store", tmp / "counter", tmp / "cwd"
        self.cwd.mkdir()
        self.conf = conf
        self.root = conf.parent
        self.env = env_for(self.store, self.counter, MOTORLAB_CONF=str(conf))

    def run(self, *args, check=True, env=None, timeout=300, root: Path | None = None, inject: str | None = None,
            cwd: Path | None = None):
        """Run the real CLI in a subprocess (optionally with a fault injected, see _inject.py)."""
        import os

        root = root or self.root
        e = dict(self.env if env is None else env)
        e["PYTHONPATH"] = str(root) + os.pathsep + e.get("PYTHONPATH", "")
        cmd = [sys.executable, "-m", "motorlab.pipeline", *args] if inject is None else \
            [sys.executable, str(Path(__file__).with_name("_inject.py")), inject, *args]
        p = forkrun.run(cmd, cwd=cwd or self.cwd, env=e, capture_output=True, text=True, timeout=timeout)
        if check and p.returncode != 0:
            raise AssertionError(f"motorlab {' '.join(args)} exited {p.returncode}\n{p.stdout}\n{p.stderr}")
        return p

    def executions(self) -> list[tuple[str, str]]:
        f = self.counter / "executions.log"
        return [tuple(l.split("\t")[:2]) for l in f.read_text().splitlines()] if f.exists() else []

    def keys(self, *overrides) -> dict[str, str]:
        import json

        p = self.run("plan", "--json", *overrides)
        return {s["stage"]: s["key"] for s in json.loads(p.stdout)["stages"]}


@pytest.fixture()
def ws(tmp_path, conf_dir) -> WS:
    return WS(tmp_path, conf_dir)


@pytest.fixture(scope="session")
def primed_store(tmp_path_factory, conf_dir) -> Path:
    """A store after one `motorlab run experiment=toy` (copied by tests that damage it)."""
    w = WS(tmp_path_factory.mktemp("primed"), conf_dir)
    w.run("run", "experiment=toy")
    return w.store


@pytest.fixture()
def primed(ws, primed_store) -> WS:
    shutil.copytree(primed_store, ws.store, symlinks=True)
    return ws

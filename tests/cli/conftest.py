"""The real console script (``motorlab`` beside the interpreter), against a temporary store."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests import forkrun
from tests.helpers import ROOT, env_for

BIN = Path(sys.executable).parent / "motorlab"


@pytest.fixture()
def ws(tmp_path):
    if not BIN.exists():
        pytest.skip("the motorlab console script is not installed beside this Python")
    store, counter, cwd = tmp_path / "store", tmp_path / "counter", tmp_path / "cwd"
    cwd.mkdir()
    env = env_for(store, counter)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["PATH"] = str(BIN.parent) + os.pathsep + env.get("PATH", "")
    env["MOTORLAB_LOG"] = str(tmp_path / "motorlab.log")
    return store, counter, cwd, env


def ml(*args: str, env, cwd, timeout: float = 600, input: str | None = None) -> subprocess.CompletedProcess:
    return forkrun.run([str(BIN), *args], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=timeout, input=input)

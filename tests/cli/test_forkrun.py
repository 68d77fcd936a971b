"""tests/forkrun.py: a command forked from the warm zygote is indistinguishable, to what the tests
look at, from the same command started by subprocess.run."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests import forkrun

SCRIPT = r"""
import json, os, sys
print(json.dumps({"path": sys.path, "argv": sys.argv, "cwd": os.getcwd(), "exe": sys.executable,
                  "env": {k: v for k, v in os.environ.items() if k.startswith("FORKRUN_")},
                  "main": __name__, "stdin": sys.stdin.read() if os.environ.get("FORKRUN_READ") else None}))
print("to stderr", file=sys.stderr)
how = os.environ.get("FORKRUN_EXIT", "")
if how == "code":
    sys.exit(3)
if how == "text":
    sys.exit("bye")
if how == "raise":
    raise ValueError("boom")
if how == "close":
    sys.stdout.close()
"""


@pytest.fixture()
def script(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "__main__.py").write_text(SCRIPT)
    (tmp_path / "s.py").write_text(SCRIPT)
    (tmp_path / "cwd").mkdir()
    return tmp_path


def _both(cmd, **kw):
    a = forkrun.run(cmd, capture_output=True, text=True, **kw)
    b = subprocess.run(cmd, capture_output=True, text=True, **kw)
    return a, b


@pytest.mark.parametrize("how", ["", "code", "text", "raise", "close"])
@pytest.mark.parametrize("kind", ["module", "script"])
def test_forked_command_matches_a_fresh_interpreter(script, kind, how):
    assert forkrun._plan([sys.executable, "-m", "pkg"]) is not None   # this command is forked
    env = dict(os.environ, PYTHONPATH=f"rel{os.pathsep}{os.pathsep}{script}{os.pathsep}{script}",
               FORKRUN_EXIT=how, FORKRUN_X="1")
    cmd = [sys.executable, "-m", "pkg", "a b", "c"] if kind == "module" else [sys.executable, str(script / "s.py"), "x"]
    a, b = _both(cmd, cwd=script / "cwd", env=env, timeout=120)
    assert (a.returncode, a.stdout) == (b.returncode, b.stdout)
    if how == "raise":   # the traceback's frames differ (runpy's in-between); its last line does not
        assert a.stderr.splitlines()[-1] == b.stderr.splitlines()[-1] == "ValueError: boom"
        assert a.stderr.startswith("to stderr\nTraceback (most recent call last):")
    else:
        assert a.stderr == b.stderr


def test_input_and_timeout(script, tmp_path):
    env = dict(os.environ, FORKRUN_READ="1")
    a, b = _both([sys.executable, str(script / "s.py")], cwd=tmp_path, env=env, input="typed\n", timeout=120)
    assert (a.returncode, a.stdout, a.stderr) == (b.returncode, b.stdout, b.stderr)
    assert '"stdin": "typed\\n"' in a.stdout
    (tmp_path / "sleep.py").write_text("import time\nprint('started', flush=True)\ntime.sleep(60)\n")
    with pytest.raises(subprocess.TimeoutExpired):
        forkrun.run([sys.executable, str(tmp_path / "sleep.py")], cwd=tmp_path, timeout=2)


def test_what_is_not_forked():
    assert forkrun._plan([sys.executable, "-c", "pass"]) is None            # peak-RSS children use -c
    assert forkrun._plan(["bash", "-c", "true"]) is None
    z = forkrun._get()
    if z is not None:   # an environment that changes what the preloaded libraries read at import
        assert forkrun._differs(dict(os.environ, OMP_NUM_THREADS="7"), z) == ["OMP_NUM_THREADS"]
        assert forkrun._differs(dict(os.environ), z) == []

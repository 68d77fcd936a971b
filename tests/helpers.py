"""Shared test helpers: run the real CLI in a subprocess against a temporary store (forked from a
warm interpreter where that is equivalent, tests/forkrun.py)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from tests import forkrun

ROOT = Path(__file__).resolve().parent.parent


#: the first-party packages of the checkout (pyproject's package-dir)
FIRST_PARTY = ("motorlab", "pipeline", "stages", "plants", "learners", "controllers", "tasks")


def compile_checkout(root: Path = ROOT) -> None:
    """With ``PYTHONDONTWRITEBYTECODE`` set (as on these machines), no process writes ``.pyc``
    files, so every CLI subprocess of the suite (and every timed command of a benchmark) compiled
    the checkout's modules from source, about 0.3 s of CPU each, where an installed library has
    pip's ``.pyc``. Byte-compiled once here, they are read as usual (the flag only stops writing),
    and a stale one is recompiled in memory by Python as always. The project scaffold's files
    (``pipeline/templates/``: ``motorlab new`` copies that tree) are left alone."""
    if not sys.flags.dont_write_bytecode:
        return
    import compileall
    import re

    for name in FIRST_PARTY:
        if (root / name).is_dir():
            compileall.compile_dir(root / name, quiet=1, workers=0, rx=re.compile(r"[/\\]templates[/\\]"))


def env_for(store: Path, counter: Path | None = None, **extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["MOTORLAB_STORE"] = str(store)
    env["MOTORLAB_PROGRESS"] = "0"
    env.pop("MOTORLAB_CONF", None)
    if counter is not None:
        counter.mkdir(parents=True, exist_ok=True)
        env["MOTORLAB_COUNTER_DIR"] = str(counter)
    env.update(extra)
    return env


def motorlab(*args: str, env: dict[str, str], cwd: Path, root: Path = ROOT, timeout: float = 600,
             check: bool = True) -> subprocess.CompletedProcess:
    env = dict(env)
    env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
    p = forkrun.run([sys.executable, "-m", "motorlab.pipeline", *args], cwd=cwd, env=env,
                    capture_output=True, text=True, timeout=timeout)
    if check and p.returncode != 0:
        raise AssertionError(f"motorlab {' '.join(args)} exited {p.returncode}\nSTDOUT:\n{p.stdout}\nSTDERR:\n{p.stderr}")
    return p


def plan(*overrides: str, env, cwd, root: Path = ROOT) -> dict[str, dict]:
    p = motorlab("plan", "--json", *overrides, env=env, cwd=cwd, root=root)
    return {s["stage"]: s for s in json.loads(p.stdout)["stages"]}


def executions(counter: Path) -> list[tuple[str, str]]:
    f = counter / "executions.log"
    if not f.exists():
        return []
    return [tuple(line.split("\t")[:2]) for line in f.read_text().splitlines() if line]


def copy_checkout(dst: Path) -> Path:
    """A second checkout of the project at another path (code + conf only)."""
    for name in ("motorlab", "pipeline", "stages", "plants", "learners", "controllers", "tasks", "conf"):
        shutil.copytree(ROOT / name, dst / name, ignore=shutil.ignore_patterns("__pycache__"))
    return dst

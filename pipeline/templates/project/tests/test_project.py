"""Every config of this project composes and validates; the experiment runs and caches."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CONF = ROOT / "conf"


def _options() -> list[tuple[str, str]]:
    return sorted((p.parent.relative_to(CONF).as_posix(), p.stem) for p in CONF.rglob("*.yaml"))


@pytest.fixture(autouse=True)
def _in_project(monkeypatch, tmp_path):
    monkeypatch.chdir(ROOT)                        # model paths are relative to the project root
    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))


@pytest.mark.parametrize("group,option", _options())
def test_every_config_composes_and_validates(group, option):
    from motorlab.pipeline.cli.app import build, compose, to_plain

    base = [] if group == "experiment" else ["experiment={{package}}"]
    overrides = base + [f"{group}={option}"]
    build(to_plain(compose(overrides)), overrides)


def _motorlab(*args: str, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "motorlab.pipeline", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900)


def test_the_experiment_runs_and_a_rerun_is_cached(tmp_path):
    env = dict(os.environ, MOTORLAB_STORE=str(tmp_path / "store"), MOTORLAB_PROGRESS="0", MPLBACKEND="Agg")
    p = _motorlab("run", "experiment={{package}}", f"hydra.run.dir={tmp_path / 'out'}", env=env)
    assert p.returncode == 0, p.stderr
    table = (tmp_path / "out" / "report" / "{{package}}.csv").read_text()
    assert "error_cm" in table and "workspace_x_cm" in table
    p = _motorlab("plan", "experiment={{package}}", env=env)
    assert p.returncode == 0, p.stderr
    assert all(line.startswith("cached") for line in p.stdout.splitlines()), p.stdout

"""The CI scripts themselves. Defect (stop 29): `.ci/run` passed `PYTHON=.ci-venv/bin/python`,
a relative path, to `.ci/lint`, which runs import-linter and mypy from a temporary directory,
where that path does not exist — CI failed with exit 127 before any test ran. `.ci/lint` now
resolves the interpreter to an absolute path first (and `.ci/run` makes its venv path absolute)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _resolved_interpreter(python: str, cwd: Path) -> str:
    """Run the interpreter-resolution lines of .ci/lint (from `PY=` to the line setting REPO) in
    bash, in ``cwd``, with ``PYTHON=python``; return the PY they leave."""
    text = (ROOT / ".ci" / "lint").read_text()
    m = re.search(r"^PY=.*?(?=^REPO=)", text, re.S | re.M)
    assert m, ".ci/lint no longer sets PY before REPO"
    script = m.group(0) + '\necho "$PY"\n'
    out = subprocess.run(["bash", "-c", script], cwd=cwd, env={**os.environ, "PYTHON": python},
                         capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1]


def test_lint_makes_a_relative_interpreter_absolute(tmp_path):
    venv_bin = tmp_path / ".ci-venv" / "bin"
    venv_bin.mkdir(parents=True)
    (venv_bin / "python").symlink_to(sys.executable)
    py = _resolved_interpreter(".ci-venv/bin/python", tmp_path)
    assert os.path.isabs(py), py
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = subprocess.run([py, "-c", "print('ok')"], cwd=elsewhere, capture_output=True, text=True)
    assert out.stdout.strip() == "ok"


def test_lint_finds_a_bare_interpreter_name_on_path(tmp_path):
    py = _resolved_interpreter("python3", tmp_path)
    assert os.path.isabs(py) and os.access(py, os.X_OK), py


def test_ci_run_passes_an_absolute_venv():
    text = (ROOT / ".ci" / "run").read_text()
    assert re.search(r'^\[\[ "\$VENV" == /\* \]\] \|\| VENV=\$\(pwd\)/\$VENV', text, re.M), \
        ".ci/run must make VENV absolute before passing $VENV/bin/python to .ci/lint"


def test_ci_run_runs_the_slow_tests_in_a_time_boxed_second_step():
    """Tests marked `slow` leave the default run (pyproject's addopts); the full-size versions of
    checks the default run makes at a quick size (`full`, always also `slow`) still run in CI:
    `.ci/run` runs the README's test command, then `-m full` under `timeout`."""
    lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines() if not ln.lstrip().startswith("#")]
    default = lines.index('"$VENV/bin/python" -m pytest -q')
    slow = [i for i, ln in enumerate(lines) if ln.startswith("timeout ") and ln.endswith("-m pytest -q -m full")]
    assert slow and slow[0] > default, lines
    import tomllib

    opts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "-m 'not slow'" in opts["addopts"]
    assert any(m.startswith("slow:") for m in opts["markers"])
    assert any(m.startswith("full:") for m in opts["markers"])


def test_every_full_test_is_also_slow():
    """A `full` test left in the default run would run twice in CI; one not in `full` would not
    run in CI at all once its quick version replaced it."""
    import re

    for path in ROOT.joinpath("tests").rglob("test_*.py"):
        if path.name == "test_ci_scripts.py":
            continue
        for line in path.read_text().splitlines():
            if "pytest.mark.full" in line:
                assert "pytest.mark.slow" in line, f"{path.name}: {line.strip()}"
            if re.search(r'id="full", marks=', line):
                assert "pytest.mark.full" in line, f"{path.name}: {line.strip()}"

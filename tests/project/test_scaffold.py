"""Issue 14, item 3: `motorlab new DIR` writes a project that runs, tests itself and caches."""
from __future__ import annotations

import os
import subprocess
import sys
import tomllib

import pytest

from tests.helpers import ROOT, env_for, motorlab


@pytest.mark.parametrize("full", [
    pytest.param(False, id="quick"),   # the project's own tests but its experiment run (4 of 5)
    pytest.param(True, id="full", marks=[pytest.mark.slow, pytest.mark.full]),   # all 5: the experiment runs and caches
])
def test_new_writes_a_project_whose_experiment_and_tests_pass(tmp_path, full):
    env = env_for(tmp_path / "store")
    p = motorlab("new", str(tmp_path / "Arm-Lab"), env=env, cwd=tmp_path)
    assert "experiment=arm_lab" in p.stdout
    proj = tmp_path / "Arm-Lab"
    py = tomllib.loads((proj / "pyproject.toml").read_text())
    assert py["project"]["dependencies"] == ["motorlab"]
    assert py["tool"]["motorlab"] == {"config_dirs": ["conf"], "packages": ["arm_lab"], "store": "artifacts"}
    for rel in ("conf/plant/arm_lab_arm.yaml", "models/arm.xml", "arm_lab/stages.py",
                "conf/experiment/arm_lab.yaml", "conf/experiment/arm_lab_sweep.yaml",
                "conf/pipeline/arm_lab.yaml", "tests/test_project.py", ".gitignore", "README.md",
                ".github/workflows/ci.yml"):
        assert (proj / rel).is_file(), rel
    assert "{{" not in "".join(f.read_text() for f in proj.rglob("*") if f.is_file() and f.suffix != ".yml")
    readme = (proj / "README.md").read_text()
    assert "pip install -e .\nmotorlab run experiment=arm_lab\n" in readme
    assert "motorlab key experiment=arm_lab" in (proj / ".github" / "workflows" / "ci.yml").read_text()
    # the project's own tests: every config composes, the experiment runs, a rerun is cached
    select = [] if full else ["-k", "test_every_config_composes_and_validates"]
    t = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *select], cwd=proj,
                       env=dict(env, PYTHONPATH=str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")),
                       capture_output=True, text=True, timeout=900)
    assert t.returncode == 0, t.stdout + t.stderr
    assert ("5 passed" if full else "4 passed, 1 deselected") in t.stdout.splitlines()[-1], t.stdout


def test_new_refuses_a_non_empty_directory_and_bad_names(tmp_path):
    env = env_for(tmp_path / "store")
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "x").write_text("")
    p = motorlab("new", str(tmp_path / "taken"), env=env, cwd=tmp_path, check=False)
    assert p.returncode == 2 and "exists and is not an empty directory" in p.stderr
    assert p.stderr.count("\n") == 1
    # Motorlab's own names are free since the one namespace; a standard-library name is not
    p = motorlab("new", str(tmp_path / "ok"), "--package", "json", env=env, cwd=tmp_path, check=False)
    assert p.returncode == 2 and "standard-library module name" in p.stderr
    assert not (tmp_path / "ok").exists()
    p = motorlab("new", str(tmp_path / "ok"), "--package", "stages", env=env, cwd=tmp_path, check=False)
    assert p.returncode == 0, p.stderr


@pytest.mark.parametrize("name,pkg", [("my-lab", "my_lab"), ("My Lab 2", "my_lab_2"), ("3arms", "lab_3arms")])
def test_package_name_from_directory(name, pkg):
    from motorlab.pipeline.cli.scaffold import package_name

    assert package_name(name) == pkg


def test_every_template_file_ships_as_package_data():
    """pyproject's package-data glob (templates/**/*) misses dotfiles: templates use dot-NAME."""
    import tomllib

    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert "templates/**/*" in data["motorlab.pipeline"]
    tpl = ROOT / "pipeline" / "templates"
    files = [p for p in tpl.rglob("*") if p.is_file() and "__pycache__" not in p.parts]
    assert len(files) >= 12
    for f in files:
        assert not any(part.startswith(".") for part in f.relative_to(tpl).parts), f

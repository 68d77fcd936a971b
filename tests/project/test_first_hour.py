"""Issue 27: a project's code errors name their file and line; the scaffold's commands work from
any subdirectory of the project; the scaffold records how Motorlab is installed."""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from tests.helpers import env_for, motorlab
from tests.project.builder import make_project


@pytest.fixture
def project(tmp_path: Path) -> Path:
    return make_project(tmp_path / "proj")


@pytest.mark.parametrize("bad, word", [(")\n", "SyntaxError"), ("import no_such_module_27\n", "ModuleNotFoundError"),
                                       ("1 / 0\n", "ZeroDivisionError")])
def test_an_error_in_project_code_names_its_file_and_line(project, tmp_path, bad, word):
    src = project / "mylab" / "myplant.py"
    lines = src.read_text().splitlines(keepends=True)
    at = next(i for i, ln in enumerate(lines) if ln.startswith("class "))   # top level, before the class
    src.write_text("".join(lines[:at]) + bad + "".join(lines[at:]))
    env = env_for(tmp_path / "store")
    p = motorlab("plan", "experiment=mytoy", env=env, cwd=project, check=False)
    err = p.stderr.strip().splitlines()
    assert p.returncode in (1, 2) and len(err) == 1, p.stderr
    assert f"{src}:{at + 1}:" in err[0] and word in err[0], err[0]
    assert "<unknown>" not in err[0] and "Traceback" not in p.stderr


def test_scaffold_commands_work_from_a_subfolder(tmp_path):
    env = env_for(tmp_path / "store")
    motorlab("new", str(tmp_path / "lab"), env=env, cwd=tmp_path)
    proj = tmp_path / "lab"
    for sub in ("models", "conf/experiment", "lab"):
        p = motorlab("plan", "--json", "experiment=lab", env=env, cwd=proj / sub)
        stages = {s["stage"] for s in json.loads(p.stdout)["stages"]}
        assert "train_data" in stages or len(stages) > 2, (sub, stages)
    # outside the project (as git outside a repository): its experiment is not there, one line
    p = motorlab("plan", "experiment=lab", env=env, cwd=tmp_path, check=False)
    assert p.returncode == 2 and "unknown option of group 'experiment'" in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_scaffold_records_how_motorlab_is_installed(tmp_path):
    from motorlab.pipeline.cli.scaffold import install_source

    src = install_source()
    assert src["kind"] in ("index", "path", "vcs", "archive")
    env = env_for(tmp_path / "store")
    motorlab("new", str(tmp_path / "lab"), env=env, cwd=tmp_path)
    proj = tmp_path / "lab"
    py = tomllib.loads((proj / "pyproject.toml").read_text())
    assert py["project"]["dependencies"] == [src["requirement"]]
    ci = (proj / ".github" / "workflows" / "ci.yml").read_text()
    assert f"pip install {src['install']} && .venv/bin/pip install -e '.[test]'" in ci
    assert "{{" not in (proj / "pyproject.toml").read_text()
    ignore = (proj / ".gitignore").read_text().splitlines()
    assert "mlflow.db" in ignore and "mlartifacts/" in ignore


def test_install_source_reads_direct_url(monkeypatch):
    """Each PEP 610 form becomes the requirement and the pip arguments that install it that way."""
    from importlib import metadata

    from motorlab.pipeline.cli import scaffold

    class Dist:
        version = "1.2.3"

        def __init__(self, direct):
            self.direct = direct

        def read_text(self, name):
            return json.dumps(self.direct) if self.direct is not None else None

    forms = [
        (None, "index", "motorlab>=1.2.3", "'motorlab==1.2.3'"),
        ({"url": "https://github.com/lab/motorlab", "vcs_info": {"vcs": "git", "commit_id": "abc123"}},
         "vcs", "motorlab @ git+https://github.com/lab/motorlab@abc123", "'motorlab @ git+https://github.com/lab/motorlab@abc123'"),
        ({"url": "https://example.org/motorlab-1.2.3.tar.gz", "archive_info": {}}, "archive",
         "motorlab @ https://example.org/motorlab-1.2.3.tar.gz", "'motorlab @ https://example.org/motorlab-1.2.3.tar.gz'"),
        ({"url": "file:///src/motorlab", "dir_info": {"editable": True}}, "path", "motorlab", "-e '/src/motorlab'"),
        ({"url": "file:///src/motorlab", "dir_info": {}}, "path", "motorlab", "'/src/motorlab'"),
    ]
    for direct, kind, req, install in forms:
        monkeypatch.setattr(metadata, "distributions", lambda name, d=direct: [Dist(d)])
        monkeypatch.setattr(scaffold, "_checkout_url", lambda: None)
        got = scaffold.install_source()
        assert (got["kind"], got["requirement"], got["install"]) == (kind, req, install), direct

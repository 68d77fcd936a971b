"""Where the config and the default store are found, for a checkout and a non-editable install."""
from pathlib import Path

import motorlab.pipeline.core.paths as paths


def test_checkout_finds_conf_and_store_beside_the_packages(monkeypatch):
    monkeypatch.delenv("MOTORLAB_CONF", raising=False)
    monkeypatch.delenv("MOTORLAB_STORE", raising=False)
    root = Path(paths.__file__).resolve().parents[2]
    assert paths.conf_dir() == root / "conf"
    assert paths.default_store() == root / "artifacts"
    monkeypatch.setenv("MOTORLAB_STORE", "/somewhere/store")
    assert paths.default_store() == Path("/somewhere/store")


def test_installed_layout_uses_share_conf_and_a_cwd_store(monkeypatch, tmp_path):
    site = tmp_path / "site-packages"          # packages without conf/ beside them
    site.mkdir()
    prefix = tmp_path / "prefix"
    (prefix / "share" / "motorlab" / "conf").mkdir(parents=True)
    monkeypatch.setattr(paths, "project_root", lambda: site)
    monkeypatch.setattr("sys.prefix", str(prefix))
    monkeypatch.delenv("MOTORLAB_CONF", raising=False)
    monkeypatch.delenv("MOTORLAB_STORE", raising=False)
    monkeypatch.chdir(tmp_path)
    assert paths.conf_dir() == prefix / "share" / "motorlab" / "conf"
    assert paths.default_store() == tmp_path / "artifacts"


def test_a_model_file_found_under_the_cwd_enters_the_cache_key(monkeypatch, tmp_path):
    """Validation and cache keys resolve a relative model path the same way (root, then cwd)."""
    from motorlab.pipeline.engine.fingerprint import file_hashes, resolve_model_file

    monkeypatch.chdir(tmp_path)
    (tmp_path / "only_here.xml").write_text("<mujoco/>")
    assert resolve_model_file("only_here.xml") == tmp_path / "only_here.xml"
    before = file_hashes({"model": "only_here.xml"})
    assert len(before) == 1
    (tmp_path / "only_here.xml").write_text("<mujoco model='edited'/>")
    assert file_hashes({"model": "only_here.xml"}) != before
    assert resolve_model_file("nowhere.xml") is None


def test_every_config_folder_ships_in_the_wheel():
    """pyproject's data-files list each conf/ folder by hand: none may be missing."""
    import tomllib

    root = Path(paths.__file__).resolve().parents[2]
    data = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["data-files"]
    shipped = {src for srcs in data.values() for src in srcs}
    folders = {p.parent for p in (root / "conf").rglob("*.yaml")}
    for f in folders:
        rel = f.relative_to(root).as_posix()
        assert f"{rel}/*.yaml" in shipped, f"{rel} is not in [tool.setuptools.data-files]"


# -- projects (issue 14) ---------------------------------------------------------------------------
def _pyproject(d: Path, table: str) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    (d / "pyproject.toml").write_text('[project]\nname = "p"\nversion = "0"\n\n' + table)
    return d


def test_project_is_found_from_a_subdirectory_and_fills_search_path_and_store(monkeypatch, tmp_path):
    from motorlab.pipeline.core.project import find_project

    root = _pyproject(tmp_path / "lab", '[tool.motorlab]\nconfig_dirs = ["conf", "more"]\nstore = "cache"\n')
    (root / "conf").mkdir()
    (root / "more").mkdir()
    (root / "a" / "b").mkdir(parents=True)
    _pyproject(root / "a", "")          # a pyproject without the table is passed over
    monkeypatch.chdir(root / "a" / "b")
    monkeypatch.delenv("MOTORLAB_STORE", raising=False)
    p = find_project()
    assert p is not None and p.root == root.resolve()
    assert paths.project_search_path() == [f"file://{root.resolve() / 'conf'}", f"file://{root.resolve() / 'more'}"]
    assert paths.default_store() == root.resolve() / "cache"
    monkeypatch.chdir(tmp_path)
    assert find_project() is None and paths.project_search_path() == []


def test_project_packages_become_importable(monkeypatch, tmp_path):
    import sys

    root = _pyproject(tmp_path / "lab2", '[tool.motorlab]\npackages = ["zz_lab_pkg"]\n')
    (root / "conf").mkdir()
    (root / "zz_lab_pkg").mkdir()
    (root / "zz_lab_pkg" / "__init__.py").write_text("X = 1\n")
    monkeypatch.chdir(root)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(root))])
    monkeypatch.setenv("PYTHONPATH", "")
    paths.project_search_path()
    import importlib

    assert importlib.import_module("zz_lab_pkg").X == 1
    sys.modules.pop("zz_lab_pkg", None)


def test_a_bad_project_table_is_one_clear_error(tmp_path):
    import pytest

    from motorlab.pipeline.core.project import ProjectError, read_project

    f = _pyproject(tmp_path / "x", '[tool.motorlab]\nconf = ["conf"]\n') / "pyproject.toml"
    with pytest.raises(ProjectError, match=r"unknown key 'conf' \(allowed: config_dirs, packages, store\)"):
        read_project(f)
    f = _pyproject(tmp_path / "y", '[tool.motorlab]\nconfig_dirs = ["nope"]\n') / "pyproject.toml"
    with pytest.raises(ProjectError, match=r"config_dirs: 'nope' is not a directory"):
        read_project(f)
    f = _pyproject(tmp_path / "z", '[tool.motorlab]\nconfig_dirs = "conf"\npackages = ["my-lab"]\n') / "pyproject.toml"
    (f.parent / "conf").mkdir()
    with pytest.raises(ProjectError, match=r"packages: 'my-lab' is not an importable"):
        read_project(f)


def test_search_path_override_merges_with_the_users(monkeypatch):
    """One merge of the search path (pipeline/config/compose.py): --config-dir entries, then the
    project's, then the user's own hydra.searchpath; each entry once."""
    from motorlab.pipeline.config import compose

    monkeypatch.setattr(paths, "project_search_path", lambda: [])
    assert compose.with_searchpath(["seed=1"]) == ["seed=1"]
    monkeypatch.setattr(paths, "project_search_path", lambda: ["file:///p/conf", "pkg://b"])
    out = compose.with_searchpath(["seed=1", "hydra.searchpath=[file:///a,pkg://b]"])
    assert out == ["seed=1", "hydra.searchpath=['file:///p/conf','pkg://b','file:///a']"]

"""Where the config and the default store are found, for a checkout and a non-editable install."""
from pathlib import Path

import pipeline.paths as paths


def test_checkout_finds_conf_and_store_beside_the_packages(monkeypatch):
    monkeypatch.delenv("MOTORLAB_CONF", raising=False)
    monkeypatch.delenv("MOTORLAB_STORE", raising=False)
    root = Path(paths.__file__).resolve().parent.parent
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
    from pipeline.fingerprint import file_hashes, resolve_model_file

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

    root = Path(paths.__file__).resolve().parent.parent
    data = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["data-files"]
    shipped = {src for srcs in data.values() for src in srcs}
    folders = {p.parent for p in (root / "conf").rglob("*.yaml")}
    for f in folders:
        rel = f.relative_to(root).as_posix()
        assert f"{rel}/*.yaml" in shipped, f"{rel} is not in [tool.setuptools.data-files]"

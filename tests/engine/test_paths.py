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

"""Issue 14, item 1: an installed plugin package adds configs the Hydra way — a SearchPathPlugin
in ``hydra_plugins/`` with a ``pkg://`` path — built and pip-installed here."""
from __future__ import annotations

import subprocess
import sys
import textwrap

from tests.helpers import env_for, plan
from tests.project.builder import with_path

FILES = {
    "pyproject.toml": """\
        [build-system]
        requires = ["setuptools>=69"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "mylab-plugin"
        version = "0.1.0"

        [tool.setuptools]
        packages = ["hydra_plugins.mylab_plugin", "mylab_plugin_conf"]

        [tool.setuptools.package-data]
        mylab_plugin_conf = ["**/*.yaml"]
        """,
    "hydra_plugins/mylab_plugin/__init__.py": "",
    "hydra_plugins/mylab_plugin/searchpath.py": """\
        from hydra.core.config_search_path import ConfigSearchPath
        from hydra.plugins.search_path_plugin import SearchPathPlugin


        class MyLabSearchPath(SearchPathPlugin):
            def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
                search_path.append(provider="mylab-plugin", path="pkg://mylab_plugin_conf")
        """,
    "mylab_plugin_conf/__init__.py": "",
    "mylab_plugin_conf/plant/stifftoy.yaml": """\
        defaults:
          - toy
        stiffness: 800.0
        """,
    "mylab_plugin_conf/experiment/plugtoy.yaml": """\
        # @package _global_
        defaults:
          - override /plant: stifftoy
          - override /pipeline: reaching
        name: plugtoy
        """,
}


def test_a_plugin_package_adds_config_groups_options(tmp_path):
    src = tmp_path / "plugin"
    for rel, text in FILES.items():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text(textwrap.dedent(text))
    target = tmp_path / "site"
    p = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(src)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert (target / "mylab_plugin_conf" / "plant" / "stifftoy.yaml").is_file()   # a real install
    env = with_path(env_for(tmp_path / "store"), target)
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    ours = plan("experiment=plugtoy", env=env, cwd=cwd)
    toy = plan("experiment=toy", env=env, cwd=cwd)
    same = plan("experiment=toy", "plant=stifftoy", env=env, cwd=cwd)
    assert ours["train_design"]["key"] == toy["train_design"]["key"]
    assert ours["train_data"]["key"] != toy["train_data"]["key"]        # stiffness 800, not 400
    assert same["train_data"]["key"] == ours["train_data"]["key"]

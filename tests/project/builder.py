"""An out-of-tree Motorlab project in a temporary directory (not one of this repo's packages):
its own plant code (a copy of the toy plant), a helper module the plant imports, and a conf/ with
``plant/mytoy.yaml`` and ``experiment/mytoy.yaml``; and fake installed distributions (real
``.dist-info`` metadata on a path of their own)."""
from __future__ import annotations

import os
import shutil
import textwrap
from pathlib import Path

from tests.helpers import ROOT

PYPROJECT = """\
[project]
name = "mylab"
version = "0.0.1"

[tool.motorlab]
config_dirs = ["conf"]
packages = ["mylab"]
"""

HELPER = """\
try:  # an optional library: whichever version is installed is part of what the plant runs
    import fakedist
except ImportError:
    fakedist = None


def scale() -> float:
    return 1.0
"""


def make_project(dst: Path) -> Path:
    (dst / "mylab").mkdir(parents=True)
    (dst / "conf" / "plant").mkdir(parents=True)
    (dst / "conf" / "experiment").mkdir(parents=True)
    (dst / "notebooks").mkdir()
    (dst / "pyproject.toml").write_text(PYPROJECT)
    (dst / "mylab" / "__init__.py").write_text("")
    (dst / "mylab" / "helper.py").write_text(HELPER)
    src = (ROOT / "plants" / "toy.py").read_text()
    assert "from motorlab.plants.base import" in src
    src = src.replace("from motorlab.plants.base import", "from mylab.helper import scale\nfrom motorlab.plants.base import", 1)
    (dst / "mylab" / "myplant.py").write_text(src)
    plant = (ROOT / "conf" / "plant" / "toy.yaml").read_text().replace("motorlab.plants.toy.ToyPlant", "mylab.myplant.ToyPlant")
    assert "mylab.myplant.ToyPlant" in plant
    (dst / "conf" / "plant" / "mytoy.yaml").write_text(plant)
    (dst / "conf" / "experiment" / "mytoy.yaml").write_text(textwrap.dedent("""\
        # @package _global_
        defaults:
          - override /plant: mytoy
          - override /design: uniform
          - override /learner: knn
          - override /pipeline: reaching
        name: mytoy
        """))
    return dst


def make_dist(site: Path, name: str, version: str) -> Path:
    """A distribution ``name`` installed (not editable) under ``site``: package + dist-info."""
    pkg = site / name
    pkg.mkdir(parents=True, exist_ok=True)
    (pkg / "__init__.py").write_text(f"VALUE = {version!r}\n")
    for old in site.glob(f"{name}-*.dist-info"):
        shutil.rmtree(old)
    info = site / f"{name}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    (info / "top_level.txt").write_text(name + "\n")
    (info / "INSTALLER").write_text("pip\n")
    (info / "RECORD").write_text(f"{name}/__init__.py,,\n{info.name}/METADATA,,\n{info.name}/RECORD,,\n")
    return info


def with_path(env: dict[str, str], *dirs: Path) -> dict[str, str]:
    env = dict(env)
    env["PYTHONPATH"] = os.pathsep.join([str(d) for d in dirs] + [env.get("PYTHONPATH", "")])
    return env


def edit(path: Path, old: str, new: str) -> None:
    s = path.read_text()
    assert old in s, f"{old!r} not in {path}"
    path.write_text(s.replace(old, new, 1))

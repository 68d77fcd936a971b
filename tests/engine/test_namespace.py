"""One import namespace: ``motorlab.*`` over the repository's code folders, and Motorlab 0.1's
spellings of ``_target_`` / ``run`` accepted with a warning that names the new one."""
from __future__ import annotations

import sys
import tomllib
import warnings
from pathlib import Path

import pytest

from motorlab.pipeline.core.legacy import modern_name, upgrade_names
from tests.helpers import ROOT, env_for, plan

FOLDERS = ("pipeline", "stages", "plants", "learners", "controllers", "tasks")


def test_every_package_folder_is_in_the_wheel():
    """pyproject's explicit package list = every folder with an ``__init__.py`` (the scaffold's
    template is package data, not a package)."""
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(meta["packages"])
    found = {"motorlab"}
    for top in FOLDERS:
        for init in (ROOT / top).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT)
            if "templates" in rel.parts:
                continue
            found.add("motorlab." + ".".join(rel.parts))
    assert listed == found
    assert {f"motorlab.{t}": t for t in FOLDERS} == {k: v for k, v in meta["package-dir"].items() if k != "motorlab"}


def test_one_top_level_name():
    import motorlab
    import motorlab.stages.simulate as sim

    assert Path(sim.__file__).resolve() == ROOT / "stages" / "simulate.py"
    assert motorlab.package_root() == ROOT
    assert not [m for m in sys.modules if m.split(".")[0] in FOLDERS], "an old top-level name was imported"


def test_old_spelling_is_rewritten_with_a_warning_naming_the_new_one():
    with pytest.warns(FutureWarning, match=r"write 'motorlab\.plants\.toy\.ToyPlant'"):
        assert modern_name("plants.toy.ToyPlant") == "motorlab.plants.toy.ToyPlant"
    cfg = {"plant": {"_target_": "plants.toy.ToyPlant", "run": 3},
           "pipeline": {"stages": {"s": {"run": "stages.design.sample"}}}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        up = upgrade_names(cfg)
    assert up["plant"]["_target_"] == "motorlab.plants.toy.ToyPlant" and up["plant"]["run"] == 3
    assert up["pipeline"]["stages"]["s"]["run"] == "motorlab.stages.design.sample"
    assert modern_name("sklearn.neighbors.KNeighborsRegressor") == "sklearn.neighbors.KNeighborsRegressor"
    assert modern_name("motorlab.plants.toy.ToyPlant") == "motorlab.plants.toy.ToyPlant"


def test_a_labs_own_tasks_package_keeps_its_names(tmp_path, monkeypatch):
    (tmp_path / "tasks").mkdir()
    (tmp_path / "tasks" / "__init__.py").write_text("class Reach:\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert modern_name("tasks.Reach") == "tasks.Reach"


def test_old_target_in_a_users_config_gives_the_same_keys(tmp_path):
    store, cwd = tmp_path / "store", tmp_path / "cwd"
    cwd.mkdir()
    env = env_for(store)
    new = plan("experiment=toy", env=env, cwd=cwd)
    old = plan("experiment=toy", "plant._target_=plants.toy.ToyPlant", env=env, cwd=cwd)
    assert {s: v["key"] for s, v in old.items()} == {s: v["key"] for s, v in new.items()}


def test_private_scikit_learn_api_sits_behind_one_module():
    """Only motorlab/_sklearn.py imports sklearn.utils._param_validation, the installed
    scikit-learn is inside its tested range, and that range is pyproject's."""
    import re
    from numbers import Integral

    import sklearn

    from motorlab import _sklearn

    lo, hi = _sklearn.SUPPORTED
    dep = next(d for d in tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
               if d.startswith("scikit-learn"))
    assert dep == f"scikit-learn>={lo},<{hi}"
    assert _sklearn._version(lo) <= _sklearn._version(sklearn.__version__) < _sklearn._version(hi)
    offenders = [str(p.relative_to(ROOT)) for top in FOLDERS for p in (ROOT / top).rglob("*.py")
                 if "_param_validation" in p.read_text()]
    assert offenders == []
    with pytest.raises(_sklearn.InvalidParameterError, match="n"):
        _sklearn.validate_parameter_constraints({"n": [_sklearn.Interval(Integral, 1, None, closed="left")]},
                                                {"n": 0}, caller_name="f")
    assert re.match(r"\d+\.\d+", sklearn.__version__)

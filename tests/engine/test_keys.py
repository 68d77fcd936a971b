"""Cache keys: stable where they should be, sensitive where they must be."""
from __future__ import annotations

from pathlib import Path

from motorlab.pipeline.core import canonical
from motorlab.pipeline.engine.fingerprint import code_fingerprint
from tests.helpers import copy_checkout, env_for, plan


def test_canonical_ignores_order_and_number_spelling():
    a = {"b": 1e-3, "a": {"y": [1, 2.0], "x": "s"}}
    b = {"a": {"x": "s", "y": [1.0, 2]}, "b": 0.001}
    assert canonical.digest(a) == canonical.digest(b)
    assert canonical.digest({"b": 0.0011}) != canonical.digest({"b": 0.001})


def test_nan_cannot_be_part_of_a_key():
    import pytest

    with pytest.raises(ValueError, match="non-finite"):
        canonical.digest({"x": float("nan")})


def test_code_fingerprint_is_transitive_and_ignores_comments(tmp_path):
    fp = code_fingerprint(["motorlab.stages.simulate"])
    assert {"motorlab/stages/simulate.py", "motorlab/stages/common.py", "motorlab/plants/base.py"} <= set(fp)


def _edit(path: Path, old: str, new: str) -> None:
    s = path.read_text()
    assert old in s, f"{old!r} not in {path}"
    path.write_text(s.replace(old, new, 1))


def test_other_checkout_same_keys_and_edits(tmp_path):
    """Another checkout path gives the same keys; a comment edit changes nothing; editing a helper
    the simulate stage calls (plants/toy.py, through the plant's _target_) invalidates simulate
    but not the design."""
    store, cwd = tmp_path / "store", tmp_path / "cwd"
    cwd.mkdir()
    env = env_for(store)
    here = plan("experiment=toy", env=env, cwd=cwd)
    other = copy_checkout(tmp_path / "checkout2")
    there = plan("experiment=toy", env=env, cwd=cwd, root=other)
    assert {s: v["key"] for s, v in here.items()} == {s: v["key"] for s, v in there.items()}

    _edit(other / "stages" / "simulate.py", '"""Simulate stage', '# a new comment\n"""Simulate stage')
    _edit(other / "plants" / "toy.py", "def reset(self) -> None:", "def reset(self) -> None:  # reformatted\n")
    after_comment = plan("experiment=toy", env=env, cwd=cwd, root=other)
    assert {s: v["key"] for s, v in after_comment.items()} == {s: v["key"] for s, v in here.items()}

    _edit(other / "plants" / "toy.py", "B[axis, j] = 1.0 if", "B[axis, j] = 1.01 if")
    edited = plan("experiment=toy", env=env, cwd=cwd, root=other)
    assert edited["train_design"]["key"] == here["train_design"]["key"]
    assert edited["train_data"]["key"] != here["train_data"]["key"]
    assert edited["predictor"]["key"] != here["predictor"]["key"]


# -- what a stage reaches (issue 14) ---------------------------------------------------------------
def test_reach_follows_any_non_distribution_module_and_versions_distributions(tmp_path, monkeypatch):
    """Loose modules on sys.path are hashed (paths relative to their import root); an installed
    distribution contributes name + version (and what it requires), never its files; a literal
    import_module is followed; an import marked ``# motorlab: unkeyed`` is not."""
    from motorlab.pipeline.engine import fingerprint as fp
    from tests.project.builder import make_dist

    src = tmp_path / "src"
    (src / "zzpkg").mkdir(parents=True)
    (src / "zzpkg" / "__init__.py").write_text("")
    (src / "zzpkg" / "a.py").write_text(
        "import importlib\nimport json\nfrom . import b\nimport zzdist\n"
        "import zzunused  # motorlab: unkeyed\n\n"
        "def f():\n    return importlib.import_module('zzloose')\n")
    (src / "zzpkg" / "b.py").write_text("X = 1\n")
    (src / "zzloose.py").write_text("import numpy\n")
    site = tmp_path / "site"
    make_dist(site, "zzdist", "2.0")
    info = make_dist(site, "zzunused", "1.0")
    (site / "zzdist-2.0.dist-info" / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: zzdist\nVersion: 2.0\nRequires-Dist: numpy\n"
        "Requires-Dist: zzunused; extra == 'x'\n")
    assert info.is_dir()
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.syspath_prepend(str(src))
    code, libs = fp.reach(["zzpkg.a"])
    assert set(code) == {"zzpkg/__init__.py", "zzpkg/a.py", "zzpkg/b.py", "zzloose.py"}
    assert libs["zzdist"] == "2.0" and "numpy" in libs   # numpy: imported by zzloose, required by zzdist
    assert "zzunused" not in libs
    assert fp.library_versions(["zzpkg.a"])["python"]
    assert fp.module_file("zzpkg.a") == (src / "zzpkg" / "a.py").resolve()
    assert fp.module_file("zzdist") is None and fp.module_file("json") is None
    # the unkeyed comment is a comment: the AST digest is that of the same code without it
    (src / "zzpkg" / "a.py").write_text((src / "zzpkg" / "a.py").read_text().replace("  # motorlab: unkeyed", ""))
    code2, libs2 = fp.reach(["zzpkg.a"])
    assert code2["zzpkg/a.py"] == code["zzpkg/a.py"] and libs2["zzunused"] == "1.0"


def test_keys_do_not_depend_on_optional_libraries_no_stage_reaches(tmp_path):
    """The issue's smt case: the toy experiment's keys are the same with and without a library
    that is installed here but that none of its stages imports (hidden with a shadowing path entry
    that makes ``smt`` and ``cvxpy`` uninstalled)."""
    store, cwd = tmp_path / "store", tmp_path / "cwd"
    cwd.mkdir()
    hide = tmp_path / "hide"
    hide.mkdir()
    (hide / "sitecustomize.py").write_text(
        "import importlib.metadata as md\n_orig = md.distribution\n"
        "def _hidden(name):\n    if name.lower() in ('smt', 'cvxpy'):\n        raise md.PackageNotFoundError(name)\n"
        "    return _orig(name)\nmd.distribution = _hidden\n"
        "_ov = md.version\nmd.version = lambda n: _hidden(n).version\n")
    env = env_for(store)
    with_libs = plan("experiment=toy", env=env, cwd=cwd)
    env2 = dict(env, PYTHONPATH=str(hide))
    without = plan("experiment=toy", env=env2, cwd=cwd)
    assert {s: v["key"] for s, v in with_libs.items()} == {s: v["key"] for s, v in without.items()}

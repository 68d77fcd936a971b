"""Issue 14, item 5: dependencies that keep keys stable, floors that match the APIs used, and a
constraints file that pins the thesis reproduction."""
from __future__ import annotations

import ast
import tomllib

from packaging.requirements import Requirement

from tests.helpers import ROOT

PY = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _reqs(lst: list[str]) -> dict[str, Requirement]:
    return {Requirement(r).name.lower(): Requirement(r) for r in lst}


def test_cvxpy_is_a_test_dependency_and_no_runtime_module_imports_it_at_load():
    runtime = _reqs(PY["project"]["dependencies"])
    assert "cvxpy" not in runtime
    assert "cvxpy" in _reqs(PY["project"]["optional-dependencies"]["test"])
    for pkg in ("pipeline", "stages", "plants", "learners", "controllers"):
        for f in (ROOT / pkg).rglob("*.py"):
            tree = ast.parse(f.read_text())
            for node in tree.body:   # module level: runs on import
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                    [node.module or ""] if isinstance(node, ast.ImportFrom) else []
                assert not any(n.split(".")[0] == "cvxpy" for n in names), f"{f} imports cvxpy at load"


def test_floors_match_the_apis_used():
    runtime = _reqs(PY["project"]["dependencies"])
    assert runtime["scikit-learn"].specifier.contains("1.6.0")
    assert not runtime["scikit-learn"].specifier.contains("1.5.2")   # validate_data, __sklearn_tags__
    assert not runtime["skops"].specifier.contains("0.9.0")          # loads(trusted=[names])


def test_thesis_constraints_pin_every_runtime_dependency_within_its_range():
    pins = {}
    for line in (ROOT / "constraints" / "thesis.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, version = line.partition("==")
            pins[name.strip().lower()] = version.strip()
    assert "cvxpy" not in pins and "pytest" not in pins
    for name, req in _reqs(PY["project"]["dependencies"]).items():
        assert name in pins, f"{name} is not pinned in constraints/thesis.txt"
        assert req.specifier.contains(pins[name], prereleases=True), f"{name}=={pins[name]} violates {req}"

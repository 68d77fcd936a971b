"""Every benchmark's imports resolve (a function-local ``from X import Y`` only fails when that
benchmark runs, e.g. ``tracking_rtf_muscles`` importing ``motorlab.controllers.hierarchical.PRESETS``
after the presets moved to ``motorlab.pipeline.config.presets``)."""
from __future__ import annotations

import ast
import importlib
import importlib.util

import pytest

from tests.helpers import ROOT

OPTIONAL = {"ray", "cvxpy", "s3fs", "gcsfs", "moto", "boto3", "botocore", "mlflow", "optuna", "myosuite"}


def _imports():
    for f in sorted((ROOT / "benchmarks").glob("*.py")):
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                for a in node.names:
                    yield pytest.param(node.module, a.name, id=f"{f.stem}:{node.lineno}:{node.module}.{a.name}")
            elif isinstance(node, ast.Import):
                for a in node.names:
                    yield pytest.param(a.name, None, id=f"{f.stem}:{node.lineno}:{a.name}")


@pytest.mark.parametrize("module,name", list(_imports()))
def test_benchmark_import_resolves(module, name):
    if module.split(".")[0] in OPTIONAL:
        pytest.importorskip(module.split(".")[0])
    mod = importlib.import_module(module)
    if name is not None and name != "*":
        assert hasattr(mod, name) or importlib.util.find_spec(f"{module}.{name}") is not None, \
            f"{module} has no {name}"

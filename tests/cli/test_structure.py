"""Item 6 of issue 13: the Hydra edge is small, the import circle is gone, GC's walk lives in gc.py."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from tests.helpers import ROOT


def _file(mod: str) -> Path | None:
    """``motorlab.pipeline.engine.engine`` → ``pipeline/engine/engine.py`` (or a package's __init__)."""
    rel = mod.split(".", 1)[1].replace(".", "/")
    for f in (ROOT / f"{rel}.py", ROOT / rel / "__init__.py"):
        if f.is_file():
            return f
    return None


def _imports(mod: str) -> set[str]:
    """Every pipeline module a module imports, at top level or inside functions."""
    tree = ast.parse(_file(mod).read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("motorlab.pipeline"):
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names if _file(f"{node.module}.{a.name}"))
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("motorlab.pipeline"))
    return out


def _closure(mod: str) -> set[str]:
    seen, todo = set(), [f"motorlab.pipeline.{mod}"]
    while todo:
        m = todo.pop()
        if m in seen or _file(m) is None:
            continue
        seen.add(m)
        todo.extend(_imports(m))
    return seen


def test_engine_and_executors_never_import_the_hydra_edge():
    assert "motorlab.pipeline.store.store" in _closure("engine.engine")   # the walk sees imports
    for mod in ("engine.engine", "engine.executors", "engine.graph", "results.report_files",
                "results.records", "store.gc", "engine.instantiate"):
        reach = _closure(mod)
        assert not [m for m in reach if m.startswith("motorlab.pipeline.cli")], (mod, sorted(reach))


def test_showing_a_config_does_not_import_the_engine():
    code = ("import sys; from motorlab.pipeline.cli.main import main; "
            "rc = main(['run', '--cfg', 'job', 'experiment=toy']); "
            "assert rc == 0; bad = [m for m in ('motorlab.pipeline.engine.engine', 'numpy', 'motorlab.pipeline.cli.app') if m in sys.modules]; "
            "assert not bad, bad")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr


def test_gc_walk_is_in_gc_module_and_cli_has_no_private_store_access():
    from motorlab.pipeline.store import gc

    assert callable(gc.reachable) and callable(gc.collect)
    src = "\n".join(f.read_text() for f in sorted((ROOT / "pipeline" / "cli").glob("*.py")))
    assert "def _reachable" not in src and "store._" not in src
    assert "sys.argv = [" not in src      # Hydra's argv is swapped in one context manager only
    for mod in ("cli/main", "cli/common", "cli/run_cmd", "cli/app", "config/compose"):   # no Hydra private classes
        tree = ast.parse((ROOT / "pipeline" / f"{mod}.py").read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                assert "_internal" not in (node.module or ""), (mod, node.module)


def test_from_spec_is_one_function_per_concern():
    from motorlab.pipeline.engine import graph

    src = Path(graph.__file__).read_text()
    tree = ast.parse(src)
    fn = next(n for c in tree.body if isinstance(c, ast.ClassDef) and c.name == "Graph"
              for n in c.body if isinstance(n, ast.FunctionDef) and n.name == "from_spec")
    assert fn.end_lineno - fn.lineno < 45, fn.end_lineno - fn.lineno
    for name in ("_check_spec", "_merge_parts", "_check_stages", "_stage_parts", "_expand_gather",
                 "_expand_foreach", "_expand_zip"):
        assert hasattr(graph, name), name

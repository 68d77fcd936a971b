"""`motorlab plan experiment=thesis` with the reaching fingerprint (issue 14) vs the old one.

The old fingerprint (a fixed list of first-party packages, a fixed list of library versions) is
kept here as the reference, swapped in for the new one in the same command; every number is a
ratio of best-of-N wall times measured in this run, alternating the two.

    python benchmarks/plan_fingerprint.py [--repeat 5] [overrides]    # default experiment=thesis
"""
from __future__ import annotations

import argparse
import ast
import hashlib
import importlib.metadata as md
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# -- the reference: pipeline/engine/fingerprint.py before issue 14 --------------------------------------
FIRST_PARTY = ("pipeline", "stages", "plants", "learners", "controllers")
RESULT_LIBS = ("numpy", "scipy", "scikit-learn", "mujoco", "cvxpy", "smt")


def _old_module_file(name):
    if name.startswith("motorlab."):      # the reference predates the one namespace
        name = name[len("motorlab."):]
    if name.split(".")[0] not in FIRST_PARTY:
        return None
    base = ROOT.joinpath(*name.split("."))
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


@lru_cache(maxsize=None)
def _old_module_info(path, mtime_ns, size):
    from motorlab.pipeline.engine.fingerprint import _strip_docstrings

    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    imports = []
    rel = path.resolve().relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    pkg = ".".join(parts)
    is_pkg = path.name == "__init__.py"
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imports.extend(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                ps = pkg.split(".")
                bp = ps if is_pkg else ps[:-1]
                bp = bp[: len(bp) - (node.level - 1)]
                base = ".".join(bp + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            imports.append(base)
            imports.extend(f"{base}.{a.name}" for a in node.names)
    digest = hashlib.sha256(ast.dump(_strip_docstrings(tree), annotate_fields=False).encode()).hexdigest()
    return digest, tuple(sorted(set(imports)))


def old_code_fingerprint(modules):
    out, todo, seen = {}, list(modules), set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        parts = name.split(".")
        for i in range(1, len(parts)):
            todo.append(".".join(parts[:i]))
        f = _old_module_file(name)
        if f is None:
            continue
        rel = f.resolve().relative_to(ROOT).as_posix()
        if rel in out:
            continue
        st = f.stat()
        d, imports = _old_module_info(f, st.st_mtime_ns, st.st_size)
        out[rel] = d
        todo.extend(imports)
    return dict(sorted(out.items()))


@lru_cache(maxsize=1)
def _old_libs():
    out = {"python": ".".join(platform.python_version_tuple()[:2])}
    for name in RESULT_LIBS:
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            pass
    return out


def old_library_versions(modules=None):
    return dict(_old_libs())


def _child(impl: str, overrides: list[str]) -> None:
    if impl == "old":
        import motorlab.pipeline.engine.engine as engine
        import motorlab.pipeline.engine.fingerprint as fp

        fp.code_fingerprint = engine.code_fingerprint = old_code_fingerprint
        fp.library_versions = engine.library_versions = old_library_versions
    from motorlab.pipeline.cli.main import main

    sys.exit(main(["plan", *overrides]))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--child", choices=["old", "new"])
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args()
    overrides = a.overrides or ["experiment=thesis"]
    if a.child:
        _child(a.child, overrides)
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, MOTORLAB_STORE=str(Path(d) / "store"), MOTORLAB_PROGRESS="0", MPLBACKEND="Agg")
        best = {"old": float("inf"), "new": float("inf")}
        for r in range(a.repeat + 1):          # round 0 warms the store's validation stamps
            for impl in ("old", "new"):
                t0 = time.perf_counter()
                subprocess.run([sys.executable, __file__, "--child", impl, *overrides], env=env, cwd=ROOT,
                               check=True, capture_output=True)
                if r:
                    best[impl] = min(best[impl], time.perf_counter() - t0)
    res = {"command": "motorlab plan " + " ".join(overrides), "old_s": best["old"], "new_s": best["new"],
           "ratio": best["new"] / best["old"], "target": "ratio <= 1.3", "ok": best["new"] / best["old"] <= 1.3}
    print(json.dumps(res, indent=1))
    out = ROOT / "benchmarks" / "results"
    out.mkdir(exist_ok=True)
    (out / "plan_fingerprint.json").write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()

"""Code, file and library fingerprints that go into cache keys.

* Code: the AST of a module (comments, formatting and docstrings do not count) and of every
  first-party module it imports, transitively.
* Files: content digests of model files a stage reads — any string in its config that names an
  existing file, plus, for MJCF, every ``<include file=…>`` and asset file, recursively.
* Libraries: versions of the packages that change numerical results.
"""
from __future__ import annotations

import ast
import hashlib
import importlib.metadata as md
import platform
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable

from pipeline.canonical import file_digest
from pipeline.paths import FIRST_PARTY, project_root

RESULT_LIBS = ("numpy", "scipy", "scikit-learn", "mujoco", "cvxpy", "smt")
MODEL_SUFFIXES = {".xml", ".mjcf", ".urdf", ".stl", ".obj", ".msh", ".png", ".csv", ".npz", ".json"}


def module_file(name: str) -> Path | None:
    """File of a first-party module ``a.b.c`` under the project root, or None."""
    if name.split(".")[0] not in FIRST_PARTY:
        return None
    base = project_root().joinpath(*name.split("."))
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return tree


@lru_cache(maxsize=None)
def _module_info(path: Path, mtime_ns: int, size: int) -> tuple[str, tuple[str, ...]]:
    src = path.read_text(encoding="utf-8")
    tree = ast.parse(src, filename=str(path))
    imports: list[str] = []
    pkg = _module_name(path)
    is_pkg = path.name == "__init__.py"
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imports.extend(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = pkg.split(".")
                base_parts = parts if is_pkg else parts[:-1]
                base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            imports.append(base)
            imports.extend(f"{base}.{a.name}" for a in node.names)
    digest = hashlib.sha256(ast.dump(_strip_docstrings(tree), annotate_fields=False).encode()).hexdigest()
    return digest, tuple(sorted(set(imports)))


def _module_name(path: Path) -> str:
    rel = path.resolve().relative_to(project_root()).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _info(path: Path) -> tuple[str, tuple[str, ...]]:
    st = path.stat()
    return _module_info(path, st.st_mtime_ns, st.st_size)


def code_fingerprint(modules: Iterable[str]) -> dict[str, str]:
    """{relative file path: AST digest} for the given modules and their first-party imports."""
    out: dict[str, str] = {}
    todo = [m for m in modules]
    seen: set[str] = set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        # importing a.b.c executes a/__init__ and a/b/__init__ too
        parts = name.split(".")
        for i in range(1, len(parts)):
            todo.append(".".join(parts[:i]))
        f = module_file(name)
        if f is None:
            continue
        rel = f.resolve().relative_to(project_root()).as_posix()
        if rel in out:
            continue
        d, imports = _info(f)
        out[rel] = d
        todo.extend(imports)
    return dict(sorted(out.items()))


def _mjcf_refs(path: Path) -> list[Path]:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError:
        return []
    base = path.parent
    meshdir = base
    for comp in root.iter("compiler"):
        for attr in ("meshdir", "assetdir"):
            if comp.get(attr):
                meshdir = base / comp.get(attr)
    refs = []
    for el in root.iter():
        f = el.get("file")
        if not f:
            continue
        if el.tag == "include":
            refs.append(base / f)
        else:
            refs.append(meshdir / f)
    return refs


def model_file_candidates(v: str) -> list[Path]:
    """Where a model file named in a config is looked for: as given if absolute, else against
    the project root, then the working directory (the order plants resolve it in)."""
    p = Path(v)
    return [p] if p.is_absolute() else [project_root() / p, Path.cwd() / p]


def resolve_model_file(v: str) -> Path | None:
    """The first of :func:`model_file_candidates` that is a file, or None."""
    return next((c for c in model_file_candidates(v) if c.is_file()), None)


def file_hashes(config: Any) -> dict[str, str]:
    """Digests of the model files named in a config subtree (and their MJCF includes)."""
    found: list[Path] = []

    def walk(v: Any) -> None:
        if isinstance(v, dict):
            for x in v.values():
                walk(x)
        elif isinstance(v, list):
            for x in v:
                walk(x)
        elif isinstance(v, str) and Path(v).suffix.lower() in MODEL_SUFFIXES and len(v) < 4096:
            p = resolve_model_file(v)
            if p is not None:
                found.append(p)

    walk(config)
    out: dict[str, str] = {}
    todo = list(found)
    while todo:
        p = todo.pop().resolve()
        try:
            rel = p.relative_to(project_root()).as_posix()
        except ValueError:
            rel = "external:" + p.name
        if rel in out or not p.is_file():
            continue
        out[rel] = file_digest(p)
        if p.suffix.lower() in (".xml", ".mjcf"):
            todo.extend(_mjcf_refs(p))
    return dict(sorted(out.items()))


@lru_cache(maxsize=1)
def library_versions() -> dict[str, str]:
    out = {"python": ".".join(platform.python_version_tuple()[:2])}
    for name in RESULT_LIBS:
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            pass
    return out

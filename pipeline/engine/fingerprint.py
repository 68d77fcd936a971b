"""Code, file and library fingerprints that go into cache keys.

* Code: every module a stage *reaches* — its function's module and the module of every
  ``_target_`` in its config, then whatever they import, transitively — that is not part of an
  installed (non-editable) distribution: this repository's packages, a project's own packages,
  editable installs, loose modules on ``sys.path``. Each is hashed by its AST (comments,
  formatting and docstrings do not count) under its path relative to its import root
  (``mylab/arm.py``), so moving a project or a checkout keeps every key.
* Libraries: a reached module that belongs to an installed distribution is not read; it
  contributes that distribution's name and version, and so does every distribution it requires
  (its ``Requires-Dist``, transitively: their code runs too). Only distributions a stage reaches
  enter its key, plus Python's minor version. The standard library is covered by the latter.
* Files: content digests of model files a stage reads — any string in its config that names an
  existing file, plus, for MJCF, every ``<include file=…>`` and asset file, recursively.

Imports are found statically: ``import x``, ``from x import y`` (also inside functions and
``try`` blocks) and ``importlib.import_module("x")`` / ``__import__("x")`` with a literal
string. A module name computed at run time is not seen (README, "Guarantees"). An import line
ending in ``# motorlab: unkeyed`` is not followed (code no stage runs, e.g. a test reference).
"""
from __future__ import annotations

import ast
import hashlib
import importlib.metadata as md
import os
import platform
import sys
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable

from motorlab.pipeline.core.canonical import file_digest, model_digest
from motorlab.pipeline.core.memo import Memo, identity, settled
from motorlab.pipeline.core.paths import project_root
from motorlab.pipeline.engine.locate import (  # noqa: F401 (Located, clear_caches: this module's API)
    _SOURCE_SUFFIXES,
    Located,
    _idx,
    _path_identity,
    clear_caches,
    module_file,
)

#: Libraries named in provenance (reports, manifests); keys use the distributions each stage reaches.
PROVENANCE_LIBS = ("numpy", "scipy", "scikit-learn", "mujoco", "pandas", "cvxpy", "smt")
MODEL_SUFFIXES = {".xml", ".mjcf", ".urdf", ".stl", ".obj", ".msh", ".png", ".csv", ".npz", ".json"}
#: A comment that keeps an import line out of keys: for a code path no stage runs (a reference
#: solver used by tests, say), so that installing that library does not change any key.
UNKEYED = "# motorlab: unkeyed"


# -- reading a module ----------------------------------------------------------------------------
def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            body = node.body
            first = body[0] if body else None
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return tree


def _literal_import(node: ast.Call) -> str | None:
    f = node.func
    fname = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
    if fname in ("import_module", "__import__") and node.args and isinstance(node.args[0], ast.Constant) \
            and isinstance(node.args[0].value, str):
        return node.args[0].value
    return None


@lru_cache(maxsize=None)
def _module_info(path: Path, module: str, mtime_ns: int, size: int) -> tuple[str, tuple[str, ...]]:
    if path.suffix not in _SOURCE_SUFFIXES:       # a compiled module outside any distribution
        return file_digest(path), ()
    src = path.read_text(encoding="utf-8")
    tree = ast.parse(src, filename=str(path))
    imports: list[str] = []
    is_pkg = path.name == "__init__.py"
    lines = src.splitlines()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)) and UNKEYED in lines[node.lineno - 1]:
            continue
        if isinstance(node, ast.Import):
            imports.extend(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = module.split(".")
                base_parts = parts if is_pkg else parts[:-1]
                base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            imports.append(base)
            imports.extend(f"{base}.{a.name}" for a in node.names if a.name != "*")
        elif isinstance(node, ast.Call):
            lit = _literal_import(node)
            if lit and not lit.startswith("."):
                imports.append(lit)
    digest = hashlib.sha256(ast.dump(_strip_docstrings(tree), annotate_fields=False).encode()).hexdigest()
    return digest, tuple(sorted(set(i for i in imports if i)))



_MODELS = Memo("model-files")   # {file: [identity, canonical digest]} across processes


def _model_facts(p: Path) -> tuple[str, list[Path]]:
    """(:func:`model_digest`, the files an MJCF includes or names) of a model file, from the
    per-user memo while the file's identity is unchanged."""
    st = p.stat()
    ident = identity(st)
    hit = _MODELS.get(str(p), ident)
    if isinstance(hit, list) and len(hit) == 2:
        return str(hit[0]), [Path(x) for x in hit[1]]
    d = model_digest(p)
    refs = _mjcf_refs(p) if p.suffix.lower() in (".xml", ".mjcf") else []
    if settled(st):
        _MODELS.put(str(p), ident, [d, [str(r) for r in refs]])
    return d, refs


# {file|function: [identity, its parameters]} across processes ("-2": with the module's PLAN_CHECKS)
_FUNCTIONS = Memo("functions-2")


def _plan_checks(tree) -> dict[str, str]:
    """The module's top-level ``PLAN_CHECKS = {argument: "module.function"}`` literal, or {}."""
    import ast

    for node in tree.body:
        target: ast.expr
        value: ast.expr | None
        if isinstance(node, ast.AnnAssign):
            target, value = node.target, node.value
        elif isinstance(node, ast.Assign) and len(node.targets) == 1:
            target, value = node.targets[0], node.value
        else:
            continue
        if isinstance(target, ast.Name) and target.id == "PLAN_CHECKS" and value is not None:
            try:
                checks = ast.literal_eval(value)
            except ValueError:
                return {}
            if isinstance(checks, dict):
                return {str(k): v for k, v in checks.items() if isinstance(v, str)}
    return {}


def function_facts(path: Path, name: str) -> dict[str, Any] | None:
    """A top-level function's parameters read from its module's source (no import):
    ``{"params": [[name, kind], …], "annotations": {name: source}, "plan_checks": {argument:
    "module.function"}}`` with kind ``keyword``, ``var_positional`` or ``var_keyword`` and
    ``plan_checks`` the module's ``PLAN_CHECKS`` literal (the plan's argument checks,
    ``config/precheck.py``); None if the module has no such function. Memoised per user while
    the file's identity is unchanged. Raises SyntaxError (and OSError) as ``ast``."""
    import ast

    st = path.stat()
    ident = identity(st)
    key = f"{path}|{name}"
    hit = _FUNCTIONS.get(key, ident)
    if isinstance(hit, dict) or (hit == "none"):
        return hit if isinstance(hit, dict) else None
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out: dict[str, Any] | None = None
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name == name:
            a = node.args
            args = a.posonlyargs + a.args + a.kwonlyargs
            params = [[x.arg, "keyword"] for x in args]
            if a.vararg:
                params.append([a.vararg.arg, "var_positional"])
            if a.kwarg:
                params.append([a.kwarg.arg, "var_keyword"])
            out = {"params": params,
                   "annotations": {x.arg: ast.unparse(x.annotation) for x in args if x.annotation is not None},
                   "plan_checks": _plan_checks(tree)}
            break
    if settled(st):
        _FUNCTIONS.put(key, ident, out if out is not None else "none")
    return out


_MODULES = Memo("modules")   # {file|module: [identity, [digest, imports]]} across processes


def _info(path: Path, module: str) -> tuple[str, tuple[str, ...]]:
    """:func:`_module_info`, from the per-user memo while the file's identity is unchanged
    (as git's index trusts stat data; pipeline/core/memo.py)."""
    st = path.stat()
    key, ident = f"{path}|{module}", identity(st)
    hit = _MODULES.get(key, ident)
    if isinstance(hit, list) and len(hit) == 2:
        return str(hit[0]), tuple(hit[1])
    info = _module_info(path, module, st.st_mtime_ns, st.st_size)
    if settled(st):
        _MODULES.put(key, ident, [info[0], list(info[1])])
    return info


# -- what a stage reaches ------------------------------------------------------------------------
_last: tuple[tuple[str, ...], tuple[str, ...], dict[str, str], dict[str, str]] | None = None


def reach(modules: Iterable[str]) -> tuple[dict[str, str], dict[str, str]]:
    """({relative file: AST digest}, {distribution: version}) of everything ``modules`` reach."""
    global _last
    mods = tuple(modules)
    idx = _idx()
    seen_before = idx.reached.get(mods)
    if seen_before is not None and all(_same(f, ident) for f, ident in seen_before[0]):
        _last = (mods, idx.path, dict(seen_before[1]), dict(seen_before[2]))
        return dict(seen_before[1]), dict(seen_before[2])
    read: list[tuple[Path, Any]] = []
    code: dict[str, str] = {}
    dists: set[str] = set()
    todo = list(mods)
    seen: set[str] = set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        parts = name.split(".")
        # importing a.b.c executes a/__init__ and a/b/__init__ too
        todo.extend(".".join(parts[:i]) for i in range(1, len(parts)))
        loc = idx.locate(name)
        if loc.kind == "dist":
            dists.update(loc.dists)
        elif loc.kind == "source" and loc.file is not None and loc.rel not in code:
            read.append((loc.file, _stat_identity(loc.file)))   # before reading: a later change is seen
            d, imports = _info(loc.file, loc.module)
            code[loc.rel] = d
            todo.extend(imports)
    libs: dict[str, str] = {}
    for name in sorted(dists):
        libs.update(idx.closure(name))
    code = dict(sorted(code.items()))
    libs = dict(sorted(libs.items()))
    _last = (mods, idx.path, code, libs)
    idx.reached[mods] = (read, dict(code), dict(libs))   # reused while no file read changed
    return code, libs


def _stat_identity(f: Path) -> Any:
    try:
        return identity(f.stat())
    except OSError:
        return None


def _same(f: Path, ident: Any) -> bool:
    return ident is not None and _stat_identity(f) == ident


def code_fingerprint(modules: Iterable[str]) -> dict[str, str]:
    """{path relative to its import root: AST digest} of every non-distribution module reached."""
    return reach(modules)[0]


def code_stamp(target: str) -> str:
    """Digest of the code a ``_target_`` runs (its module and everything it reaches, by AST;
    the libraries it reaches, by version) and of where relative paths resolve from: what a fact
    learnt by importing the target (pipeline/core/memo.py) depends on."""
    from motorlab.pipeline.core import canonical

    mod = target.rpartition(".")[0]
    # where the code lives counts too: keys are the same for two checkouts of the same code, but
    # what the code reports (a plant's model files, as absolute paths) is not
    where = module_file(mod) or module_file(mod.rpartition(".")[0])
    return canonical.digest({"code": code_fingerprint([mod]), "libs": library_versions([mod]),
                             "where": str(where or ""), "path": list(sys.path),
                             "cwd": os.getcwd(), "project": os.environ.get("MOTORLAB_PROJECT_ROOT", "")})


def _python() -> dict[str, str]:
    return {"python": ".".join(platform.python_version_tuple()[:2])}


def library_versions(modules: Iterable[str] | None = None) -> dict[str, str]:
    """Python's minor version plus, with ``modules``, every installed distribution they reach
    (a stage's key); without, the versions of :data:`PROVENANCE_LIBS` (reports, manifests)."""
    if modules is None:
        return dict(_provenance_libs())
    mods = tuple(modules)
    if _last is not None and _last[0] == mods and _last[1] == tuple(sys.path):
        libs = _last[3]          # code_fingerprint(modules) just walked the same modules
    else:
        libs = reach(mods)[1]
    return {**_python(), **libs}


@lru_cache(maxsize=1)
def _provenance_libs() -> tuple[tuple[str, str], ...]:
    out = _python()
    for name in PROVENANCE_LIBS:
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            pass
    return tuple(out.items())


# -- model files ---------------------------------------------------------------------------------
def _mjcf_refs(path: Path) -> list[Path]:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError:
        return []
    base = path.parent
    meshdir = base
    for comp in root.iter("compiler"):
        for attr in ("meshdir", "assetdir"):
            if d := comp.get(attr):
                meshdir = base / d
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
    the package root, the project root, then the working directory (the order plants resolve it
    in: :func:`motorlab._paths.file_candidates`)."""
    from motorlab._paths import file_candidates

    return file_candidates(v)


def resolve_model_file(v: str) -> Path | None:
    """The first of :func:`model_file_candidates` that is a file, or None."""
    return next((c for c in model_file_candidates(v) if c.is_file()), None)


def named_model_files(config: Any) -> list[Path]:
    """Model files a config subtree names: strings with a model-file suffix that resolve to a
    file (:func:`resolve_model_file`), in the order they appear."""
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
    return found


def file_hashes(config: Any) -> dict[str, str]:
    """Digests of the model files named in a config subtree (and their MJCF includes)."""
    found = named_model_files(config)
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
        out[rel], refs = _model_facts(p)   # XML in canonical form: comments do not count
        todo.extend(refs)
    return dict(sorted(out.items()))

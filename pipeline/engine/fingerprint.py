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
import importlib.machinery
import importlib.metadata as md
import importlib.util
import json
import os
import platform
import re
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable

from motorlab.pipeline.core.canonical import file_digest, model_digest
from motorlab.pipeline.core.memo import Memo, identity, settled
from motorlab.pipeline.core.paths import project_root

#: Libraries named in provenance (reports, manifests); keys use the distributions each stage reaches.
PROVENANCE_LIBS = ("numpy", "scipy", "scikit-learn", "mujoco", "pandas", "cvxpy", "smt")
MODEL_SUFFIXES = {".xml", ".mjcf", ".urdf", ".stl", ".obj", ".msh", ".png", ".csv", ".npz", ".json"}
_STDLIB = frozenset(sys.stdlib_module_names) | frozenset(sys.builtin_module_names)
_SOURCE_SUFFIXES = (".py",)
#: A comment that keeps an import line out of keys: for a code path no stage runs (a reference
#: solver used by tests, say), so that installing that library does not change any key.
UNKEYED = "# motorlab: unkeyed"
_EXT_SUFFIXES = tuple(importlib.machinery.EXTENSION_SUFFIXES)


# -- where a module lives ------------------------------------------------------------------------
@dataclass(frozen=True)
class Located:
    """What a dotted name resolves to.

    kind: ``source`` (hash the file), ``dist`` (contributes ``dists``), ``none`` (stdlib, not
    installed, a namespace directory or an attribute of an already-reached module).
    """

    kind: str
    file: Path | None = None
    module: str = ""          # dotted name of ``file``'s module (for relative imports)
    rel: str = ""             # ``file`` relative to its import root
    dists: tuple[str, ...] = ()


_NONE = Located("none")


class _Index:
    """Per-``sys.path`` caches: module locations and the installed distributions."""

    def __init__(self) -> None:
        self.path = tuple(sys.path)
        # distribution facts from the per-user memo while no sys.path directory changed (an
        # install, upgrade or removal changes its directory's identity)
        self._env_key, self._env_ident = "|".join(self.path), _path_identity(self.path)
        self._env: dict[str, Any] = _ENV.get(self._env_key, self._env_ident) or {}
        self.tops: dict[str, Any] = {}
        self.located: dict[str, Located] = {}
        #: reach() results: {modules: ([(file, identity)], code, libs)}, checked by re-stat
        self.reached: dict[tuple[str, ...], tuple[list[tuple[Path, Any]], dict[str, str], dict[str, str]]] = {}
        self._owners: dict[str, list[str]] | None = None
        self._dists: dict[str, md.Distribution | None] = {}
        self._records: dict[str, frozenset[str]] = {}
        self._closure: dict[str, dict[str, str]] = {}
        self._metas: dict[str, tuple[str, tuple[str, ...]] | None] = {}
        self._top_owners: dict[str, tuple[str, ...]] = {}

    # distributions ------------------------------------------------------------------------------
    def owners(self, top: str) -> list[str]:
        """Distributions that claim top-level import name ``top``."""
        if self._owners is None:
            memo = self._env.get("top_level")
            self._owners = memo if isinstance(memo, dict) else _top_level_map()
            if memo is None:
                self._remember("top_level", self._owners)
        return self._owners.get(top, [])

    def _remember(self, what: str, value: Any) -> None:
        if self._env_ident is not None:
            self._env[what] = value
            _ENV.put(self._env_key, self._env_ident, self._env)

    def dist(self, name: str) -> md.Distribution | None:
        key = _canon(name)
        if key not in self._dists:
            try:
                self._dists[key] = md.distribution(name)
            except md.PackageNotFoundError:
                self._dists[key] = None
        return self._dists[key]

    def record(self, name: str) -> frozenset[str]:
        if name not in self._records:
            d = self.dist(name)
            files = (d.files or []) if d is not None else []
            self._records[name] = frozenset(str(Path(str(d.locate_file(f))).resolve()) for f in files)  # type: ignore[union-attr]
        return self._records[name]

    def _meta(self, name: str) -> tuple[str, tuple[str, ...]] | None:
        """(version, names of the installed distributions it requires here), or None."""
        key = _canon(name)
        if key not in self._metas:
            d = self.dist(name)
            if d is None:
                self._metas[key] = None
            else:
                deps = (_required_name(r) for r in d.requires or [])
                self._metas[key] = (d.version, tuple(x for x in deps if x and self.dist(x) is not None))
        return self._metas[key]

    def closure(self, name: str) -> dict[str, str]:
        """{distribution: version} for ``name`` and everything it requires, transitively."""
        key = _canon(name)
        memo = self._env.setdefault("closure", {})
        if key not in self._closure and isinstance(memo.get(key), dict):
            self._closure[key] = memo[key]
        if key not in self._closure:
            out: dict[str, str] = {}
            todo = [name]
            while todo:
                n = todo.pop()
                if _canon(n) in out:
                    continue
                m = self._meta(n)
                if m is None:
                    continue
                out[_canon(n)] = m[0]
                todo.extend(m[1])
            self._closure[key] = out
            memo[key] = out
            self._remember("closure", memo)
        return self._closure[key]

    # modules ------------------------------------------------------------------------------------
    def top(self, top: str) -> Any:
        if top not in self.tops:
            # An imported package's spec carries the ``__path__`` its ``__init__`` set up
            # (``motorlab`` adds the checkout to its own); ``find_spec`` alone would not see it.
            mod = sys.modules.get(top)
            spec = getattr(mod, "__spec__", None) if mod is not None else None
            if spec is None:
                try:
                    spec = importlib.util.find_spec(top)
                except (ImportError, ValueError, AttributeError):
                    spec = None
            self.tops[top] = spec
        return self.tops[top]

    def locate(self, name: str) -> Located:
        if name not in self.located:
            self.located[name] = self._locate(name)
        return self.located[name]

    def _locate(self, name: str) -> Located:
        parts = name.split(".")
        top = parts[0]
        if not top or top in _STDLIB:
            return _NONE
        spec = self.top(top)
        if spec is None:
            return _NONE
        owners = self.top_owners(top)
        if len(owners) == 1:          # the usual case: one distribution owns the whole package
            return Located("dist", dists=owners)
        found = _find_file(spec, parts)
        if found is None:
            return _NONE
        file, module, root = found
        if owners:                    # a namespace shared by several distributions (mujoco, …)
            mine = [n for n in owners if file is not None and str(file) in self.record(n)]
            return Located("dist", dists=tuple(mine or owners))
        if file is None:
            return _NONE
        return Located("source", file=file, module=module, rel=_module_path(module, file))

    def top_owners(self, top: str) -> tuple[str, ...]:
        """Non-editable installed distributions that hold top-level module ``top`` where it is
        imported from (empty: its code is hashed)."""
        if top in self._top_owners:
            return self._top_owners[top]
        spec = self.top(top)
        where: list[Path] = []
        if spec is not None:
            if spec.submodule_search_locations:
                where = [Path(p).resolve() for p in spec.submodule_search_locations]
            elif spec.origin:
                where = [Path(spec.origin).resolve()]
        cands = set()
        for name in self.owners(top) if where else []:
            d = self.dist(name)
            if d is None or _is_editable(d):
                continue
            try:
                base = Path(str(d.locate_file(""))).resolve()
            except (OSError, TypeError):
                continue
            if any(w == base or base in w.parents for w in where):
                cands.add(name)
        self._top_owners[top] = tuple(sorted(cands))
        return self._top_owners[top]


def _module_path(module: str, file: Path) -> str:
    """Where a module's file sits relative to its import root, from its dotted name
    (``motorlab.stages.simulate`` → ``motorlab/stages/simulate.py``): the same wherever the
    folders are on disk (a checkout mapped into the namespace, a wheel, a moved copy)."""
    parts = module.split(".")
    if file.name.startswith("__init__."):
        return "/".join(parts + [file.name])
    return "/".join(parts[:-1] + [file.name])


def _find_file(spec: Any, parts: list[str]) -> tuple[Path | None, str, Path] | None:
    """(file, or None for a namespace directory; the file's module name; its import root) of a
    dotted name, found on disk below its top-level package without importing anything."""
    if spec.submodule_search_locations is None:   # a plain top-level module
        if not spec.origin or not Path(spec.origin).is_file():
            return None
        f = Path(spec.origin).resolve()
        return f, parts[0], f.parent
    locs = [Path(p).resolve() for p in spec.submodule_search_locations]
    if not locs:
        return None
    file = Path(spec.origin).resolve() if spec.origin and Path(spec.origin).is_file() else None
    depth = 1
    for i, part in enumerate(parts[1:], start=1):
        hit, nxt = None, []
        for loc in locs:
            d = loc / part
            if (d / "__init__.py").is_file():
                hit, nxt = d / "__init__.py", [d]
                break
            if (loc / f"{part}.py").is_file():
                hit = loc / f"{part}.py"
                break
            ext = next((loc / f"{part}{s}" for s in _EXT_SUFFIXES if (loc / f"{part}{s}").is_file()), None)
            if ext is not None:
                hit = ext
                break
            if d.is_dir():
                nxt.append(d)    # a namespace portion
        if hit is None and not nxt:
            break                # ``part`` is an attribute of the module found so far
        file, depth, locs = hit, i + 1, nxt
        if not nxt:              # a module file: what follows are attributes
            break
    if file is None:
        return None, ".".join(parts[:depth]), locs[0].parents[depth - 1] if locs else Path("/")
    up = depth if file.name == "__init__.py" else depth - 1
    root = file.parent
    for _ in range(up):
        root = root.parent
    return file, ".".join(parts[:depth]), root


def _top_level_map() -> dict[str, list[str]]:
    """{top-level import name: [distribution, …]} for every distribution on ``sys.path``: what
    ``importlib.metadata.packages_distributions`` gives, read as plain text (its RECORD parsing
    builds a path object per line and dominated ``plan`` on large environments)."""
    out: dict[str, set[str]] = {}
    for d in md.distributions():
        meta = getattr(d, "_path", None)
        if isinstance(meta, Path):
            name = meta.name.rpartition(".")[0].split("-")[0]
        else:
            name = d.metadata["Name"] or ""
        if not name:
            continue
        tops: set[str] = set()
        declared = d.read_text("top_level.txt")
        if declared:
            tops = {t.strip().split("/")[0] for t in declared.splitlines() if t.strip()}
        else:
            for line in (d.read_text("RECORD") or "").splitlines():
                first = line.split(",", 1)[0].split("/", 1)
                head = first[0]
                if not head or head.startswith(".") or head.endswith((".dist-info", ".data", ".pth")) \
                        or head == "__pycache__":
                    continue
                if len(first) == 1:          # a top-level module file: foo.py, foo.cpython-311-….so
                    head = head.split(".", 1)[0] if head.endswith((".py", *_EXT_SUFFIXES)) else ""
                if head:
                    tops.add(head)
        for t in tops:
            out.setdefault(t, set()).add(name)
    return {k: sorted(v) for k, v in out.items()}


def _canon(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


_REQ_NAME = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)")


def _required_name(req: str) -> str | None:
    """The distribution a ``Requires-Dist`` line names, if it applies here without extras."""
    try:
        from packaging.requirements import Requirement

        r = Requirement(req)
        if r.marker is not None and not r.marker.evaluate({"extra": ""}):
            return None
        return r.name
    except ImportError:  # no packaging: be conservative about markers we cannot evaluate
        name, _, marker = req.partition(";")
        if "extra" in marker:
            return None
        m = _REQ_NAME.match(name)
        return m.group(1) if m else None
    except Exception:
        return None


def _is_editable(d: md.Distribution) -> bool:
    """An editable install (PEP 660 ``direct_url.json``), or the ``*.egg-info`` that a build
    leaves in a source tree (a checkout on ``sys.path``): its code is hashed, not versioned."""
    try:
        txt = d.read_text("direct_url.json")
        if txt and json.loads(txt).get("dir_info", {}).get("editable"):
            return True
    except (OSError, ValueError):
        pass
    meta = getattr(d, "_path", None)
    if isinstance(meta, Path) and meta.name.endswith(".egg-info"):
        src = meta.parent
        return (src / "pyproject.toml").is_file() or (src / "setup.py").is_file()
    return False


_index: _Index | None = None


def _idx() -> _Index:
    """The cache for the current ``sys.path`` (rebuilt when it changes)."""
    global _index
    if _index is None or _index.path != tuple(sys.path):
        _index = _Index()
    return _index


def clear_caches() -> None:
    """Forget module locations and distribution metadata (after installing or moving code)."""
    global _index
    _index = None
    importlib.invalidate_caches()


def module_file(name: str) -> Path | None:
    """Source file of module ``a.b.c`` when its code is hashed (not an installed distribution)."""
    loc = _idx().locate(name)
    return loc.file if loc.kind == "source" and loc.module == name else None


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


_ENV = Memo("environment")   # {sys.path: [identity of its directories, distribution facts]}


def _path_identity(path: tuple[str, ...]) -> list[Any] | None:
    """Identity of every ``sys.path`` directory (None when one changed too recently to trust)."""
    out: list[Any] = []
    for p in path:
        try:
            st = os.stat(p or ".")
        except OSError:
            out.append(None)
            continue
        if not settled(st):
            return None
        out.append(identity(st))
    return out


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


_FUNCTIONS = Memo("functions")   # {file|function: [identity, its parameters]} across processes


def function_facts(path: Path, name: str) -> dict[str, Any] | None:
    """A top-level function's parameters read from its module's source (no import):
    ``{"params": [[name, kind], …], "annotations": {name: source}}`` with kind ``keyword``,
    ``var_positional`` or ``var_keyword``; None if the module has no such function. Memoised per
    user while the file's identity is unchanged. Raises SyntaxError (and OSError) as ``ast``."""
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
                   "annotations": {x.arg: ast.unparse(x.annotation) for x in args if x.annotation is not None}}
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
    the project root, then the working directory (the order plants resolve it in)."""
    p = Path(v)
    if p.is_absolute():
        return [p]
    project = os.environ.get("MOTORLAB_PROJECT_ROOT")   # the user's project (core.project.activate)
    return [project_root() / p] + ([Path(project) / p] if project else []) + [Path.cwd() / p]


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

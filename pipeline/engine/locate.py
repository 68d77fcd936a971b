"""Where a dotted module name lives, for the code fingerprint (:mod:`.fingerprint`): a source
file to hash (this repository, a project, an editable install, a loose module on ``sys.path``),
an installed distribution (its name and version, and those of what it requires), or nothing
(the standard library, a namespace directory). One index per ``sys.path``, with the
distributions' facts memoised per user while every ``sys.path`` directory keeps its identity."""
from __future__ import annotations

import importlib.machinery
import importlib.metadata as md
import importlib.util
import json
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from motorlab.pipeline.core.memo import Memo, identity, settled

_STDLIB = frozenset(sys.stdlib_module_names) | frozenset(sys.builtin_module_names)
_SOURCE_SUFFIXES = (".py",)
_EXT_SUFFIXES = tuple(importlib.machinery.EXTENSION_SUFFIXES)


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


def source_file(name: str) -> Path | None:
    """The ``.py`` file of module ``a.b.c`` wherever it is installed — hashed or part of an
    installed distribution (Motorlab from a wheel, keyed by its version) — found on disk without
    importing it; None for a namespace, an extension or a name that is not a module."""
    idx = _idx()
    parts = name.split(".")
    spec = idx.top(parts[0]) if parts[0] else None
    found = _find_file(spec, parts) if spec is not None else None
    if found is None or found[0] is None or found[1] != name or found[0].suffix != ".py":
        return None
    return found[0]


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

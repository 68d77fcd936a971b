"""A user's project: a directory with a ``pyproject.toml`` holding a ``[tool.motorlab]`` table.

.. code-block:: toml

    [tool.motorlab]
    config_dirs = ["conf"]      # Hydra config dirs, beside Motorlab's conf/ (default: ["conf"])
    packages = ["mylab"]        # the project's code packages, importable from its root
    store = "artifacts"         # default store, relative to the project root (default: artifacts)

The project is the nearest such ``pyproject.toml`` in the working directory or its parents
(``pyproject.toml`` files without the table are passed over). Its config dirs join Hydra's search
path as ``file://`` entries, so ``plant=myarm`` sits beside ``plant=finger``; its packages are
made importable (the project root goes on ``sys.path`` when they are not installed).
"""
from __future__ import annotations

import importlib.util
import os
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

ALLOWED_KEYS = ("config_dirs", "packages", "store")


class ProjectError(ValueError):
    """A ``[tool.motorlab]`` table that cannot be used; the message names the key."""


@dataclass(frozen=True)
class Project:
    root: Path
    config_dirs: tuple[Path, ...]
    packages: tuple[str, ...]
    store: Path | None


def _str_list(v: object, where: str) -> tuple[str, ...]:
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
        raise ProjectError(f"{where}: expected a list of non-empty strings, got {v!r}")
    return tuple(v)


def read_project(pyproject: Path) -> Project | None:
    """The project described by ``pyproject``'s ``[tool.motorlab]`` table (None: no table)."""
    try:
        data = tomllib.loads(pyproject.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ProjectError(f"{pyproject}: cannot read it as TOML ({e})") from None
    table = data.get("tool", {}).get("motorlab")
    if table is None:
        return None
    where = f"{pyproject} [tool.motorlab]"
    if not isinstance(table, dict):
        raise ProjectError(f"{where}: expected a table")
    unknown = sorted(set(table) - set(ALLOWED_KEYS))
    if unknown:
        raise ProjectError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(ALLOWED_KEYS)})")
    root = pyproject.parent.resolve()
    dirs = []
    for d in _str_list(table.get("config_dirs", ["conf"]), f"{where} config_dirs"):
        p = (root / d).resolve()
        if not p.is_dir():
            raise ProjectError(f"{where} config_dirs: {d!r} is not a directory under {root}")
        dirs.append(p)
    packages = _str_list(table.get("packages", []), f"{where} packages")
    for pkg in packages:
        if not pkg.isidentifier():
            raise ProjectError(f"{where} packages: {pkg!r} is not an importable top-level name")
    store = table.get("store", "artifacts")
    if not isinstance(store, str) or not store:
        raise ProjectError(f"{where} store: expected a path string, got {store!r}")
    return Project(root=root, config_dirs=tuple(dirs), packages=packages,
                   store=root / store)


def _find(start: Path) -> Project | None:
    for d in (start, *start.parents):
        f = d / "pyproject.toml"
        if f.is_file():
            p = read_project(f)
            if p is not None:
                return p
    return None


def find_project(start: Path | None = None) -> Project | None:
    """The project that ``start`` (default: the working directory) is in, or None."""
    return _find((start or Path.cwd()).resolve())


def activate(project: Project) -> None:
    """Make the project's packages importable (here and in worker processes), and its root the
    place relative model paths resolve against (``MOTORLAB_PROJECT_ROOT``), wherever in the
    project the command runs."""
    os.environ["MOTORLAB_PROJECT_ROOT"] = str(project.root)
    missing = [p for p in project.packages if _spec(p) is None]
    root = str(project.root)
    if missing and root not in sys.path:
        sys.path.insert(0, root)
        importlib.invalidate_caches()
        old = os.environ.get("PYTHONPATH")
        os.environ["PYTHONPATH"] = root + (os.pathsep + old if old else "")
    still = [p for p in missing if _spec(p) is None]
    if still:
        raise ProjectError(f"{project.root / 'pyproject.toml'} [tool.motorlab] packages: {still[0]!r} "
                           f"is neither installed nor a package under {project.root}")


def _spec(name: str):
    try:
        return importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None


def search_path_entries() -> list[str]:
    """``file://`` entries of the current project's config dirs (activating its packages)."""
    project = find_project()
    if project is None:
        return []
    activate(project)
    return [f"file://{d}" for d in project.config_dirs]

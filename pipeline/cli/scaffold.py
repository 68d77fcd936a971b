"""``motorlab new DIR``: write a working project from the templates in ``pipeline/templates/project``.

Template files are package data. In their contents and paths ``{{package}}`` becomes the
project's import name and ``{{name}}`` its distribution name; a leading ``dot-`` in a path
becomes ``.`` (``dot-gitignore`` → ``.gitignore``: wheels drop nothing, globs miss no dotfile).
"""
from __future__ import annotations

import os
import re
from importlib import resources
from pathlib import Path

TEMPLATE = "project"
MAX_PACKAGE = 100


class ScaffoldError(ValueError):
    pass


def package_name(name: str) -> str:
    """An importable name for a directory name: ``My-Lab 2`` → ``my_lab_2``."""
    pkg = re.sub(r"\W+", "_", name.strip().lower()).strip("_")
    if not pkg:
        raise ScaffoldError(f"cannot make a package name from {name!r}; pass --package NAME")
    return pkg if not pkg[0].isdigit() else f"lab_{pkg}"


def _files(root) -> list[tuple[str, bytes]]:
    out = []

    def walk(node, rel: str) -> None:
        for child in node.iterdir():
            if child.name == "__pycache__":
                continue
            r = f"{rel}/{child.name}" if rel else child.name
            if child.is_dir():
                walk(child, r)
            else:
                out.append((r, child.read_bytes()))

    walk(root, "")
    return sorted(out)


def package_problem(pkg: str) -> str | None:
    """Why ``pkg`` cannot be a project's import name (None: it can): an ASCII identifier that is
    no keyword, no standard-library module (``json``, ``tasks`` is fine) and not ``motorlab``."""
    import keyword
    import sys

    if not (pkg.isascii() and pkg.isidentifier()):
        return "is not an ASCII Python identifier (letters, digits, underscores; not starting with a digit)"
    if len(pkg) > MAX_PACKAGE:
        return f"has {len(pkg)} characters (at most {MAX_PACKAGE})"
    if keyword.iskeyword(pkg) or keyword.issoftkeyword(pkg):
        return "is a Python keyword"
    if pkg in sys.stdlib_module_names or pkg in sys.builtin_module_names:
        return "is a standard-library module name and would shadow it"
    if pkg == "motorlab":
        return "is Motorlab's own import name"
    return None


def _check_directory(directory: Path) -> None:
    """The project directory can be made: every name in it fits the filesystem (255 bytes) and
    its nearest existing ancestor is a writable directory (``new afile/sub`` is refused)."""
    from motorlab.pipeline.core.safepath import UnsafePath, check_creatable_dir

    for part in directory.parts:
        if len(os.fsencode(part)) > 255:
            raise ScaffoldError(f"directory name {part[:40]!r}… has {len(os.fsencode(part))} bytes "
                                "(a file name has at most 255); choose a shorter one")
    try:
        check_creatable_dir(directory, "new")
    except UnsafePath as e:
        raise ScaffoldError(str(e)) from None


def new_project(directory: Path, package: str | None = None) -> list[Path]:
    """Write the project into ``directory`` (absent or empty); returns the files written."""
    directory = Path(directory)
    _check_directory(directory)
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        raise ScaffoldError(f"{directory} exists and is not an empty directory; choose a new one")
    name = directory.resolve().name
    pkg = package or package_name(name)
    problem = package_problem(pkg)
    if problem:
        raise ScaffoldError(f"package name {pkg[:60]!r}{'…' if len(pkg) > 60 else ''} {problem}; choose another with --package")
    dist = re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-._") or pkg
    subst = {"{{package}}": pkg, "{{name}}": dist}
    written = []
    for rel, data in _files(resources.files("motorlab.pipeline") / "templates" / TEMPLATE):
        parts = [("." + p[4:]) if p.startswith("dot-") else p for p in rel.split("/")]
        target = "/".join(parts)
        for k, v in subst.items():
            target = target.replace(k, v)
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            out = data
        else:
            for k, v in subst.items():
                text = text.replace(k, v)
            out = text.encode("utf-8")
        p = directory / target
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(out)
        written.append(p)
    return written

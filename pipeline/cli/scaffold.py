"""``motorlab new DIR``: write a working project from the templates in ``pipeline/templates/project``.

Template files are package data. In their contents and paths ``{{package}}`` becomes the
project's import name and ``{{name}}`` its distribution name; ``{{motorlab_requirement}}`` the
requirement Motorlab was installed by here and ``{{motorlab_install}}`` the pip arguments that
install it that way (:func:`install_source`: a version from an index, a path, a VCS URL or an
archive URL, from the distribution's ``direct_url.json``, PEP 610); a leading ``dot-`` in a path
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


def install_source(dist: str = "motorlab") -> dict[str, str]:
    """How ``dist`` is installed in this environment: ``{"kind", "requirement", "install",
    "note"}``. ``kind``: ``index`` (a version from a package index: ``motorlab>=0.1.0``, the CI
    installs ``==`` that version),
    ``vcs`` (``motorlab @ git+URL@commit``), ``archive`` (``motorlab @ URL``), ``path`` (a local
    directory; ``editable`` when installed with -e: the CI installs it the same way, which works
    only where that path exists)."""
    import json
    from importlib import metadata

    found = list(metadata.distributions(name=dist))
    if not found:
        return {"kind": "index", "requirement": dist, "install": dist, "note": f"{dist} is not installed here"}
    # the installed one with PEP 610 metadata first (a checkout's own .egg-info has none)
    raws = [(d, d.read_text("direct_url.json")) for d in found]
    d, raw = next(((d, r) for d, r in raws if r), raws[0])
    info = json.loads(raw) if raw else None
    if not isinstance(info, dict) and dist == "motorlab":
        info = _checkout_url()   # run from a checkout without an install record: that checkout
    if not isinstance(info, dict) or not info.get("url"):
        req = f"{dist}>={d.version}"
        return {"kind": "index", "requirement": req, "install": f"'{dist}=={d.version}'",
                "note": f"{dist} {d.version} from a package index"}
    url = str(info["url"])
    if "vcs_info" in info:
        vcs = info["vcs_info"]
        ref = vcs.get("commit_id") or vcs.get("requested_revision")
        full = f"{vcs.get('vcs', 'git')}+{url}" + (f"@{ref}" if ref else "")
        return {"kind": "vcs", "requirement": f"{dist} @ {full}", "install": f"'{dist} @ {full}'",
                "note": f"{dist} from {full}"}
    if "archive_info" in info:
        return {"kind": "archive", "requirement": f"{dist} @ {url}", "install": f"'{dist} @ {url}'",
                "note": f"{dist} from the archive {url}"}
    editable = bool((info.get("dir_info") or {}).get("editable"))
    path = url[len("file://"):] if url.startswith("file://") else url
    # the dependency stays the bare name: a direct file:// reference would make `pip install -e .`
    # reinstall Motorlab over the (editable) checkout; the CI installs it from the path first
    return {"kind": "path", "requirement": dist,
            "install": (f"-e '{path}'" if editable else f"'{path}'"),
            "note": f"{dist} from the local directory {path}{' (editable)' if editable else ''}; "
                    "the CI installs it from there, so it runs where that path exists (a "
                    "self-hosted runner) — publish Motorlab or point it at a VCS URL otherwise"}


def _checkout_url() -> dict | None:
    """Motorlab running from a source checkout (``pyproject.toml`` beside its packages)."""
    from motorlab import package_root

    root = package_root()
    return {"url": root.as_uri(), "dir_info": {"editable": True}} if (root / "pyproject.toml").is_file() else None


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
    src = install_source()
    subst = {"{{package}}": pkg, "{{name}}": dist, "{{motorlab_requirement}}": src["requirement"],
             "{{motorlab_install}}": src["install"], "{{motorlab_note}}": src["note"]}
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

"""The one place where Motorlab decides whether a path may be written, renamed or deleted.

Rules (README "Guarantees"):

* Every path Motorlab writes, renames or deletes is resolved and checked to lie inside a base
  it was given: the store, the run directory, or the file the user named (:func:`inside`).
* Names — pin names, the run's ``name``, experiment names that end up in file names — are
  validated as names, never interpreted as paths (:func:`check_name`).
* Inside the store, no component of a path that is written or deleted may be a symlink
  (:func:`no_links`): a planted ``objects/ab -> /elsewhere`` is never followed.
* Only files whose names are valid object digests, at their content address, are ever deleted
  from ``objects/`` (:func:`unlink_object`); manifests only as ``manifests/ab/<key>.json``.

Every refusal raises :class:`UnsafePath` (a ``ValueError``) with one line naming the path and the
rule it broke.
"""
from __future__ import annotations

import os
import re
import stat
from pathlib import Path

#: what a name may be: letters, digits, ``_``, ``-``, ``.``; not starting with ``.`` or ``-``
NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}\Z")
NAME_RULE = "letters, digits, '_', '-' and '.', not starting with '.' or '-', at most 100 characters"
DIGEST_RE = re.compile(r"^[0-9a-f]{64}\Z")


class UnsafePath(ValueError):
    """A path or name would leave the place it must stay in; nothing was written or deleted."""


def check_name(value: object, what: str) -> str:
    """``value`` if it is a plain name (no ``/``, ``\\``, ``..``, NUL, not absolute); else raise."""
    if not isinstance(value, str) or not NAME_RE.match(value):
        raise UnsafePath(f"{what}: {value!r} is not a plain name (allowed: {NAME_RULE})")
    return value


def is_digest(name: str) -> bool:
    return bool(DIGEST_RE.match(name))


def inside(base: str | os.PathLike, path: str | os.PathLike, what: str = "path") -> Path:
    """``path`` resolved (symlinks followed as the OS would) if it lies inside ``base``
    (also resolved); else raise. Relative paths are taken relative to ``base``."""
    b = Path(base).resolve()
    p = Path(path)
    p = (p if p.is_absolute() else b / p).resolve()
    if p != b and b not in p.parents:
        raise UnsafePath(f"{what}: {path} resolves to {p}, outside {b}")
    return p


def first_link(root: str | os.PathLike, path: str | os.PathLike) -> Path | None:
    """The first existing component of ``path`` below ``root`` that is a symlink, or ``None``.

    Raises :class:`UnsafePath` when ``path`` is not below ``root`` or a component is ``..``.
    Missing tail components end the walk (they will be created)."""
    root, path = Path(root), Path(path)
    try:
        rel = path.relative_to(root)
    except ValueError:
        raise UnsafePath(f"{path} is outside {root}") from None
    if any(part in ("..", "") for part in rel.parts):
        raise UnsafePath(f"{rel} leaves {root}")
    cur = root
    for part in rel.parts:
        cur = cur / part
        try:
            st = os.lstat(cur)
        except (FileNotFoundError, NotADirectoryError):
            return None
        if stat.S_ISLNK(st.st_mode):
            return cur
    return None


def no_links(root: str | os.PathLike, path: str | os.PathLike, what: str = "path") -> Path:
    """``path`` (absolute, below ``root``) if no existing component below ``root`` is a symlink
    and none is ``..``; else raise. Missing tail components are fine (they will be created)."""
    try:
        link = first_link(root, path)
    except UnsafePath as e:
        raise UnsafePath(f"{what}: {e}") from None
    if link is not None:
        raise UnsafePath(f"{what}: {link.relative_to(root)} in {root} is a symlink (never followed)")
    return Path(path)


def object_path(root: Path, digest: str) -> Path:
    if not is_digest(digest):
        raise UnsafePath(f"object name {digest!r} is not a sha256 digest")
    return root / "objects" / digest[:2] / digest


def _unlink_regular(root: Path, path: Path) -> bool:
    """Delete ``path`` if it is a regular file reached from ``root`` through no symlink."""
    no_links(root, path, "delete")
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return False
    if not stat.S_ISREG(st.st_mode):
        raise UnsafePath(f"refusing to delete {path}: not a regular file")
    os.unlink(path)
    return True


def unlink_object(root: Path, path: Path) -> bool:
    """Delete ``path`` only if it is a regular file at ``root/objects/<ab>/<digest>`` whose name
    is a valid digest with the right prefix, reached through no symlink. True if deleted."""
    rel = path.relative_to(root).parts if root in path.parents else ()
    if not (len(rel) == 3 and rel[0] == "objects" and is_digest(rel[2]) and rel[1] == rel[2][:2]):
        raise UnsafePath(f"refusing to delete {path}: not an object path in {root}")
    return _unlink_regular(root, path)


def unlink_manifest(root: Path, path: Path) -> bool:
    """Delete a manifest file at ``root/manifests/<ab>/<key>.json`` (reached through no symlink)."""
    rel = path.relative_to(root).parts if root in path.parents else ()
    if not (len(rel) == 3 and rel[0] == "manifests" and rel[2].endswith(".json")
            and is_digest(rel[2][:-5]) and rel[1] == rel[2][:2]):
        raise UnsafePath(f"refusing to delete {path}: not a manifest path in {root}")
    return _unlink_regular(root, path)


def output_file(dest: str | os.PathLike, what: str = "output file") -> Path:
    """The file the user named for writing (``export --to``, ``compare --out``'s files): refuse
    a directory, a missing parent directory, a symlink, or anything but a regular file (a
    device, FIFO, socket) at the destination; returns it absolute. Call it again right before
    the final rename."""
    p = Path(dest).absolute()
    if p.is_dir():
        raise UnsafePath(f"{what}: {dest} is a directory (name a file, e.g. {Path(dest) / 'pack.tgz'})")
    if os.path.islink(p):
        raise UnsafePath(f"{what}: {dest} is a symlink (name a regular file)")
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        raise UnsafePath(f"{what}: {p.parent} is not a directory") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise UnsafePath(f"{what}: {dest} exists and is not a regular file (a device, FIFO or socket); "
                         "only a regular file is ever replaced")
    if not p.parent.is_dir():
        raise UnsafePath(f"{what}: directory {p.parent} does not exist")
    return p


def check_creatable_dir(path: str | os.PathLike, what: str = "directory") -> Path:
    """``path`` if it is a directory or can be created as one (its nearest existing ancestor is
    a writable directory); else raise naming the path and why. For ``hydra.run.dir`` before a
    run starts (hook for pipeline/cli/common.py's pre-validation)."""
    p = Path(path).absolute()
    cur = p
    while not os.path.lexists(cur):
        cur = cur.parent
    if not cur.is_dir():
        raise UnsafePath(f"{what}: {path} cannot be created ({cur} is not a directory)")
    if cur == p:
        if not os.access(p, os.W_OK | os.X_OK):
            raise UnsafePath(f"{what}: {path} is not writable")
        return p
    if not os.access(cur, os.W_OK | os.X_OK):
        raise UnsafePath(f"{what}: {path} cannot be created ({cur} is not writable)")
    probe = cur / f".motorlab-probe-{os.getpid()}"    # root passes access(); the kernel decides
    try:
        os.mkdir(probe)
        os.rmdir(probe)
    except OSError as e:
        raise UnsafePath(f"{what}: {path} cannot be created in {cur} ({e.strerror})") from None
    return p


def first_non_utf8(files: "list[Path] | os.PathLike | str", suffix: str = ".yaml") -> Path | None:
    """The first file (of a list, or below a directory, ending in ``suffix``) that is not UTF-8
    text — to name the culprit when composing a config fails with UnicodeDecodeError (hook for
    pipeline/cli/common.py)."""
    paths = sorted(Path(files).rglob(f"*{suffix}")) if not isinstance(files, list) else files
    for f in paths:
        try:
            with open(f, "rb") as fh:
                fh.read(1 << 20).decode("utf-8")
        except UnicodeDecodeError:
            return Path(f)
        except OSError:
            continue
    return None

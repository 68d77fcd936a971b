"""Reading MJCF files for :class:`~motorlab.plants.mjcf.MjcfPlant`: model paths, the spec with
Motorlab's sensors, the files a model includes or loads, MuJoCo warning counters."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import mujoco
import numpy as np


def repo_root() -> Path:
    """The directory holding Motorlab's subpackages (``motorlab.package_root``)."""
    from motorlab import package_root

    return package_root()


def resolve_model_path(model: str | Path) -> Path:
    """Absolute path of an MJCF: absolute as given; relative against the repo root, then the
    user's project root, then cwd (:func:`motorlab._paths.file_candidates`)."""
    from motorlab._paths import file_candidates

    candidates = file_candidates(model)
    for c in candidates:
        if c.is_file():
            return c.resolve()
    if any(c.is_dir() for c in candidates):
        raise FileNotFoundError(f"model: {str(model)!r} is a directory, not an MJCF file")
    raise FileNotFoundError(
        f"model: MJCF model {str(model)!r} not found (tried {', '.join(str(c) for c in candidates)})")


def load_spec(path: Path) -> mujoco.MjSpec:
    """Parse an MJCF by its content (a ``<mujoco>`` XML document, whatever the file is called);
    raises ValueError naming the file and what is wrong with it."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, UnicodeDecodeError, OSError) as e:
        raise ValueError(f"model: {str(path)!r} is not an MJCF file (not XML: {e})") from None
    if root.tag != "mujoco":
        raise ValueError(f"model: {str(path)!r} is not an MJCF file (root element <{root.tag}>, "
                         "expected <mujoco>)")
    try:
        if path.suffix.lower() == ".xml":
            return mujoco.MjSpec.from_file(str(path))
        spec = mujoco.MjSpec.from_string(path.read_text())
        spec.modelfiledir = str(path.parent)
        return spec
    except ValueError as e:
        msg = " ".join(str(e).split())
        raise ValueError(f"model: {str(path)!r} does not parse as MJCF ({msg})") from None


def _state_offsets(m: mujoco.MjModel, spec: int) -> dict[int, tuple[int, int]]:
    """(start, size) of each state element inside a state vector of the given spec."""
    out, pos = {}, 0
    for member in mujoco.mjtState.__members__.values():
        bit = int(member)
        if bit == 0 or bit & (bit - 1) or bit >= (1 << int(mujoco.mjtState.mjNSTATE)):
            continue  # composite specs and the count
        if spec & bit:
            size = mujoco.mj_stateSize(m, bit)
            out[bit] = (pos, size)
            pos += size
    return out


def _warning_counts(d: mujoco.MjData) -> np.ndarray:
    return np.array(d.warning.number, copy=True)


def _warning_names(delta: np.ndarray) -> list[str]:
    return [mujoco.mjtWarning(i).name for i in np.flatnonzero(delta)]


def model_files(path: str | Path) -> list[Path]:
    """The MJCF at ``path`` and every file it uses: recursive ``<include file>``, meshes,
    textures, height fields and skins (resolved with the ``<compiler>`` asset directories).
    Files that do not exist are left out. Sorted, absolute."""
    main = Path(path).resolve()
    found: set[Path] = set()
    dirs = {"meshdir": None, "texturedir": None, "assetdir": None}
    assets: list[tuple[str, str]] = []  # (kind, file attribute)

    def visit(f: Path) -> None:
        if f in found or not f.is_file():
            return
        found.add(f)
        root = ET.parse(f).getroot()
        for el in root.iter():
            if el.tag == "compiler":
                for k in dirs:
                    if el.get(k) is not None:
                        dirs[k] = el.get(k)
            elif el.tag == "include" and el.get("file"):
                inc = Path(el.get("file"))
                for cand in (f.parent / inc, main.parent / inc):
                    if cand.is_file():
                        visit(cand.resolve())
                        break
            elif el.tag in ("mesh", "skin", "hfield", "texture") and el.get("file"):
                assets.append((el.tag, el.get("file")))
            if el.tag == "texture":
                for attr in ("fileright", "fileleft", "fileup", "filedown", "filefront",
                             "fileback"):
                    if el.get(attr):
                        assets.append((el.tag, el.get(attr)))

    visit(main)
    for kind, name in assets:
        sub = dirs["texturedir"] if kind == "texture" else dirs["meshdir"]
        sub = sub if sub is not None else dirs["assetdir"]
        cands = [main.parent / (sub or "") / name, main.parent / name]
        for c in cands:
            if c.is_file():
                found.add(c.resolve())
                break
    return sorted(found)


class _NullBar:
    def update(self, n: int = 1) -> None:
        pass


@contextmanager
def _null_progress(total: int | None = None, desc: str = "") -> Iterator[_NullBar]:
    yield _NullBar()


def _rebuild(cls, params):
    return cls(**params)

"""Where things are: the project root, the config directory, the store."""
from __future__ import annotations

import os
from pathlib import Path

#: Motorlab's own top-level packages (what a wheel of this repository installs). Cache keys do
#: not use this list: pipeline/engine/fingerprint.py follows every import, wherever it leads.
#: Every first-party module lives under the one top-level name ``motorlab`` (``motorlab/__init__.py``).
FIRST_PARTY = ("motorlab",)


def project_root() -> Path:
    """The checkout (or installed tree) that holds the first-party packages."""
    from motorlab import package_root

    return package_root()


def conf_dir() -> Path:
    """The Hydra config directory: ``$MOTORLAB_CONF``, else ``conf/`` beside the packages
    (editable install or checkout), else the copy installed under ``<prefix>/share/motorlab``."""
    env = os.environ.get("MOTORLAB_CONF")
    if env:
        return Path(env).resolve()
    here = project_root() / "conf"
    if here.is_dir():
        return here
    import sys

    shared = Path(sys.prefix) / "share" / "motorlab" / "conf"
    if shared.is_dir():
        return shared
    raise FileNotFoundError(f"cannot find Motorlab's conf/ (looked at {here} and {shared}); "
                            "set MOTORLAB_CONF")


def default_store() -> Path:
    """``$MOTORLAB_STORE``, else the project's ``[tool.motorlab] store`` (``artifacts/`` in the
    project root by default), else ``artifacts/`` in the checkout (or editable install), else — a
    non-editable install, whose packages sit in site-packages — ``./artifacts`` under the
    working directory (like Hydra's ``outputs/``)."""
    env = os.environ.get("MOTORLAB_STORE")
    if env:
        return Path(env)
    from motorlab.pipeline.core.project import find_project

    project = find_project()
    if project is not None and project.store is not None:
        return project.store
    root = project_root()
    if (root / "conf").is_dir():
        return root / "artifacts"
    return Path.cwd() / "artifacts"


def project_search_path() -> list[str]:
    """Extra Hydra config search-path entries (``file://DIR`` or ``pkg://module``) of the user's
    project, placed beside Motorlab's own ``conf/``: the ``config_dirs`` of the nearest
    ``pyproject.toml`` (working directory or a parent) with a ``[tool.motorlab]`` table, whose
    ``packages`` this also makes importable (pipeline/core/project.py). Empty when there is no project.
    Installed plugin packages add theirs through Hydra's ``SearchPathPlugin`` instead."""
    from motorlab.pipeline.core.project import search_path_entries

    return search_path_entries()

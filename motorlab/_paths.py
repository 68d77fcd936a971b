"""Where a relative file named in a config (an MJCF, a waypoint CSV) is looked for: one rule for
the plants that open it and the cache keys that hash it. Here, beside :func:`motorlab.package_root`,
because both the domain folders and ``pipeline/`` use it and neither may import the other."""
from __future__ import annotations

import os
from pathlib import Path

from motorlab import package_root


def file_candidates(name: str | Path) -> list[Path]:
    """``name`` itself if absolute; else against the package root (the checkout or the installed
    tree), then the user's project root (``$MOTORLAB_PROJECT_ROOT``, set when a project is found,
    so commands work from any subdirectory of it), then the working directory."""
    p = Path(name)
    if p.is_absolute():
        return [p]
    project = os.environ.get("MOTORLAB_PROJECT_ROOT")
    return [package_root() / p] + ([Path(project) / p] if project else []) + [Path.cwd() / p]

"""Rewrite constraints/thesis.txt: Motorlab's runtime dependencies (no extras), transitively, at
the versions installed in the running environment.

    .venv/bin/python constraints/update.py     # in the venv the thesis was reproduced with
"""
from __future__ import annotations

import importlib.metadata as md
import platform
import re
from pathlib import Path

from packaging.requirements import Requirement


def _canon(n: str) -> str:
    return re.sub(r"[-_.]+", "-", n).lower()


def runtime_pins(root: str = "motorlab") -> dict[str, tuple[str, str]]:
    seen: dict[str, tuple[str, str]] = {}

    def walk(req: str) -> None:
        r = Requirement(req)
        if r.marker is not None and not r.marker.evaluate({"extra": ""}):
            return
        if _canon(r.name) in seen:
            return
        try:
            d = md.distribution(r.name)
        except md.PackageNotFoundError:
            return
        seen[_canon(r.name)] = (d.metadata["Name"], d.version)
        for sub in d.requires or []:
            walk(sub)

    for req in md.distribution(root).requires or []:
        walk(req)
    return dict(sorted(seen.items()))


def main() -> None:
    py = ".".join(platform.python_version_tuple()[:2])
    lines = ["# The versions the thesis reproduction (README tables) was run with: Motorlab's runtime",
             f"# dependencies and theirs, pinned (Python {py}, {platform.system()} {platform.machine()}).",
             "#   pip install -e . -c constraints/thesis.txt",
             "# Written by constraints/update.py (runtime dependencies only; extras are not pinned)."]
    lines += [f"{name}=={version}" for name, version in runtime_pins().values()]
    Path(__file__).with_name("thesis.txt").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()

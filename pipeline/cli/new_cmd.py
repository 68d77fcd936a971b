"""``motorlab new``: a project scaffold."""
from __future__ import annotations

import argparse
from pathlib import Path

from motorlab.pipeline.cli.common import EXIT_CODES, OK, Verb, _err, _verbosity, register


# -- new: a project scaffold ------------------------------------------------------------------------
def _new_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("directory", metavar="DIR", help="the project directory to create (must not exist or be empty)")
    p.add_argument("--package", metavar="NAME", help="import name of the project's code (default: from DIR)")
    _verbosity(p)


def cmd_new(a: argparse.Namespace) -> int:
    """Scaffold a project (pipeline/cli/scaffold.py)."""
    from motorlab.pipeline.cli.scaffold import ScaffoldError, new_project

    try:
        files = new_project(Path(a.directory), a.package)
    except ScaffoldError as e:
        return _err(str(e))
    exp = next(f.stem for f in files if f.parent.name == "experiment" and not f.stem.endswith("_sweep"))
    print(f"wrote {len(files)} files to {a.directory}; next: cd {a.directory} && pip install -e . "
          f"&& motorlab run experiment={exp}")
    return OK


register(Verb("new", "write a new project (config, plant, stage, experiment, sweep, tests, CI)",
              _new_args, cmd_new, epilog=EXIT_CODES))

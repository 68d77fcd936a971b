"""``motorlab runs`` and ``compare``: finding and comparing results."""
from __future__ import annotations

import argparse
import json
import sys

from motorlab.pipeline.cli.common import (
    EXIT_CODES,
    FAILED,
    OK,
    Verb,
    _err,
    _level,
    _setup_logging,
    _verbosity,
    register,
)
from motorlab.pipeline.cli.store_cmds import _store, _store_arg


# -- runs / compare (pipeline.runs) --------------------------------------------------------------
def _runs_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--experiment", metavar="NAME", help="only runs and sweeps of this experiment")
    p.add_argument("--status", metavar="S",
                   help="only this status: ok, failed or partial (a sweep with some failed jobs)")
    p.add_argument("--json", action="store_true", help="print the list as JSON")
    _store_arg(p)
    _verbosity(p)


def cmd_runs(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.results.runs import RunsError, format_runs, list_runs

    try:
        entries = list_runs(_store(a.store).root, experiment=a.experiment, status=a.status)
    except RunsError as e:
        return _err(str(e))
    print(json.dumps(entries, indent=1, default=str) if a.json else format_runs(entries))
    return OK


register(Verb("runs", "list recorded runs and sweeps, newest first (filter by experiment, status)",
              _runs_args, cmd_runs, epilog=EXIT_CODES))


def _compare_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("runs", nargs="*", metavar="RUN",
                   help="run or sweep directories, sweep ids or run record names")
    p.add_argument("--experiment", metavar="NAME", help="compare the recorded jobs of this experiment")
    p.add_argument("--last", type=int, metavar="N", help="with --experiment: only the newest N jobs")
    p.add_argument("--sort", metavar="COL", help="sort the rows by this column (e.g. error_cm)")
    p.add_argument("--out", metavar="DIR", help="also write NAME.csv/.md/.parquet into DIR")
    p.add_argument("--name", default="compare", help="file name stem for --out (default: compare)")
    _store_arg(p)
    _verbosity(p)


def cmd_compare(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.core.safepath import UnsafePath, check_name
    from motorlab.pipeline.results.runs import RunsError, compare

    try:
        check_name(a.name, "--name")
        df = compare(_store(a.store).root, a.runs, experiment=a.experiment, last=a.last, sort=a.sort)
    except (RunsError, UnsafePath) as e:
        return _err(str(e))
    if a.out:
        from motorlab.pipeline.core.safepath import check_creatable_dir, output_file
        from motorlab.pipeline.results.report_files import write_table

        try:   # a directory (or one that can be made); only regular files in it are replaced
            out = check_creatable_dir(a.out, "compare --out")
            if out.exists():
                for ext in (".csv", ".md", ".parquet"):
                    output_file(out / f"{a.name}{ext}", "compare --out")
            files = write_table(df, out, a.name)
        except UnsafePath as e:
            return _err(f"{e}; nothing written")
        except OSError as e:
            return _err(f"compare --out {a.out}: {e.strerror or e}", FAILED)
        print(f"comparison table: {', '.join(map(str, files))} ({len(df)} rows)", file=sys.stderr)
    import pandas as pd

    with pd.option_context("display.width", 200, "display.max_columns", 50):
        print(df.to_string(index=False))
    return OK


register(Verb("compare", "one table across runs, sweeps or an experiment's last N jobs",
              _compare_args, cmd_compare, epilog=EXIT_CODES))

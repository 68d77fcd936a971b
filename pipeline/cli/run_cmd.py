"""``motorlab run``: Hydra's app with Hydra's flags, one job or a sweep (``-m``)."""
from __future__ import annotations

import argparse
import json
import os
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator

from motorlab.pipeline.cli.common import (
    EXIT_CODES,
    FAILED,
    OK,
    OVERRIDES_HELP,
    USAGE,
    Verb,
    _err,
    _level,
    _log_traceback,
    _message,
    _require_overrides,
    _setup_logging,
    _source,
    _user_error_types,
    _verbosity,
    expand_jobs,
    fail,
    log,
    prevalidate,
    register,
    store_arg,
    version,
)

# -- run ------------------------------------------------------------------------------------------
RUN_USAGE = "motorlab run [-m] [Hydra flags] [-q | -v] [OVERRIDE ...]"
NO_JOB_FLAGS = ("help", "hydra_help", "version", "cfg", "info", "shell_completion")


def _run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("-h", "--help", action="store_true",
                   help="the application's help: config groups and their options, the config (Hydra's --help)")
    p.add_argument("--hydra-help", action="store_true", help="Hydra's own help (its flags and config)")
    p.add_argument("--version", action="store_true", help="show Motorlab's version (with Hydra's and Python's) and exit")
    p.add_argument("-c", "--cfg", choices=["job", "hydra", "all"],
                   help="print the composed config instead of running (job, hydra or all)")
    p.add_argument("--resolve", action="store_true", help="with --cfg: resolve interpolations before printing")
    p.add_argument("-p", "--package", help="with --cfg: print only this config package (e.g. learner)")
    p.add_argument("--info", nargs="?", const="all",
                   choices=["all", "config", "defaults", "defaults-tree", "plugins", "searchpath"],
                   help="print Hydra information (default: all) instead of running")
    p.add_argument("-sc", "--shell-completion", metavar="install=SHELL",
                   help="shell completion: install=bash|zsh|fish prints a script to eval, "
                        "e.g. eval \"$(motorlab run -sc install=bash)\"")
    p.add_argument("-r", "--run", action="store_true", help="run one job (the default)")
    p.add_argument("-m", "--multirun", action="store_true",
                   help="run a sweep with the configured launcher and sweeper (hydra/sweeper=optuna …)")
    p.add_argument("-cp", "--config-path", metavar="DIR",
                   help="the primary config directory instead of Motorlab's conf/ (relative to the working directory)")
    p.add_argument("-cn", "--config-name", metavar="NAME", help="the primary config's name (default: config)")
    p.add_argument("-cd", "--config-dir", metavar="DIR",
                   help="an extra config directory on the search path (e.g. your own experiments)")
    _verbosity(p)
    store_arg(p)
    p.add_argument("overrides", nargs="*", metavar="OVERRIDE", help=OVERRIDES_HELP)


def _hydra_argv(a: argparse.Namespace, overrides: list[str]) -> list[str]:
    argv: list[str] = []
    for flag, attr in (("--help", "help"), ("--hydra-help", "hydra_help"), ("--version", "version"),
                       ("--resolve", "resolve"), ("--run", "run"), ("--multirun", "multirun")):
        if getattr(a, attr):
            argv.append(flag)
    for flag, attr in (("--cfg", "cfg"), ("--package", "package"), ("--shell-completion", "shell_completion"),
                       ("--config-name", "config_name"), ("--config-dir", "config_dir")):
        if getattr(a, attr):
            argv += [flag, str(getattr(a, attr))]
    if a.config_path:
        argv += ["--config-path", str(Path(a.config_path).absolute())]
    if a.info:
        argv += ["--info", a.info]
    if a.quiet:   # Hydra's logging: the console shows warnings only (the job's log file keeps all)
        overrides = overrides + ["+hydra.job_logging.handlers.console.level=WARNING",
                                 "hydra.hydra_logging.root.level=WARNING"]
    elif a.verbose:
        overrides = overrides + ["hydra.verbose=[motorlab]"]   # debug lines of Motorlab's logger
    return argv + overrides


@contextmanager
def _argv(argv: list[str]) -> Iterator[None]:
    """Hydra's ``main`` reads its command line from ``sys.argv`` only (there is no public entry
    point taking an argument list), so it is swapped for the call and restored after."""
    saved = sys.argv
    sys.argv = argv
    try:
        yield
    finally:
        sys.argv = saved


def _hydra(argv: list[str], task: Callable[[Any], Any]) -> int:
    import hydra

    from motorlab.pipeline.core.paths import conf_dir

    main = hydra.main(version_base=None, config_path=str(conf_dir()), config_name="config")(task)
    with _argv(["motorlab"] + argv):
        try:
            main()
        except SystemExit as e:
            return int(e.code or 0) if not isinstance(e.code, str) else FAILED
    return OK


def _job_task(failed_single: dict[str, Any]):
    def task(cfg):
        from hydra.core.hydra_config import HydraConfig

        from motorlab.pipeline.cli.app import run_job

        try:
            rec = run_job(cfg)
            return rec.get("objective", rec) if isinstance(rec, dict) else rec
        except Exception as e:
            hc = HydraConfig.get()
            logpath = Path(hc.runtime.output_dir) / f"{hc.job.name}.log"
            _log_traceback(e, logpath)   # the full traceback goes to the job's log file only
            if str(hc.mode) == "RunMode.MULTIRUN":
                # one line here; the sweep table and the CLI name the failed job. A sweeper that
                # optimises gets NaN (a failed trial) instead of an exception with a traceback.
                log.error("job %s failed: %s (log: %s)", hc.job.num, _message(e), logpath)
                return float("nan") if cfg.get("objective") else None
            failed_single.update(msg=_message(e), log=str(logpath),
                                 code=USAGE if isinstance(e, _user_error_types()) else FAILED)
            return None
    return task


def cmd_run(a: argparse.Namespace) -> int:
    from motorlab.pipeline.config.compose import with_searchpath

    if a.version:   # Motorlab's version first (Hydra's own --version names only Hydra)
        print(version())
        return OK
    overrides = with_searchpath(list(a.overrides))
    runs_job = not any(getattr(a, f) for f in NO_JOB_FLAGS)
    if runs_job:   # a flag that only shows something (--info, --cfg) prints through Hydra's own
        _setup_logging(_level(a))   # logging; a root handler here would print every line twice
    n_jobs = 0
    if runs_job:
        _require_overrides(a, "run")
        try:
            n_jobs = prevalidate(list(a.overrides), a.multirun, _source(a))
        except Exception as e:
            return fail(e)
        if n_jobs:
            os.environ["MOTORLAB_SWEEP_JOBS"] = str(n_jobs)
    failed_single: dict[str, Any] = {}
    if not runs_job:
        code = _hydra(_hydra_argv(a, overrides), _job_task(failed_single))
        sys.stdout.flush()
        return USAGE if code else OK   # a flag that runs nothing fails only on a bad command line
    from motorlab.pipeline.cli.app import MotorlabCallback

    MotorlabCallback.last_sweep, MotorlabCallback.last_report = {}, None
    code = _hydra(_hydra_argv(a, overrides), _job_task(failed_single))
    if failed_single:
        return _err(failed_single["msg"], failed_single["code"], failed_single["log"])
    if a.multirun and MotorlabCallback.last_sweep:
        _gather_remote_records(a)   # jobs with private stores share only the remote
        return _finish_sweep(code, n_jobs)
    if code == OK and MotorlabCallback.last_report:
        print(f"report: {MotorlabCallback.last_report}")   # always the last line
    return FAILED if code else OK


def _gather_remote_records(a: argparse.Namespace) -> None:
    """With ``remote.push`` the sweep's job records went to the remote (each job may have had a
    private store): copy them into the store the sweep table is built from."""
    from motorlab.pipeline.cli.app import MotorlabCallback, make_store
    from motorlab.pipeline.config.compose import compose, to_plain
    from motorlab.pipeline.store import remote as rm

    try:
        jobs, _ = expand_jobs(list(a.overrides), True, _source(a))
        block = to_plain(compose(jobs[0], _source(a))).get("remote") or {}
        if not (isinstance(block, dict) and block.get("push")):
            return
        r = rm.resolve(block.get("name"), block.get("url"))
        sweep_id = Path(MotorlabCallback.last_sweep["dir"]).name
        got = r.records(sweep_id)
    except Exception as e:   # the table is then built from the local records only
        log.warning("could not read the sweep's job records from the remote: %s", e)
        return
    store = make_store({"store": MotorlabCallback.last_sweep["store"]})
    for name, data in got.items():
        try:
            store.write_record(f"sweeps/{sweep_id}/{name}", json.loads(data))
        except ValueError:
            log.warning("remote job record %s of sweep %s is not JSON; skipped", name, sweep_id)


def _finish_sweep(code: int, n_jobs: int) -> int:
    from motorlab.pipeline.cli.app import MotorlabCallback, finish_sweep, make_store

    sweep_dir = Path(MotorlabCallback.last_sweep["dir"])
    store = make_store({"store": MotorlabCallback.last_sweep["store"]})
    df, failed = finish_sweep(sweep_dir, store)
    for r in failed:
        print(f"motorlab: job {r.get('job')} ({' '.join(r.get('overrides', []))}) failed: "
              f"{r.get('error', '?')} (log: {r.get('run_dir')})", file=sys.stderr)
    if failed or (df is not None and n_jobs and len(df) < n_jobs):
        code = code or FAILED
    if df is not None:
        sys.stderr.flush()
        print(f"sweep table: {sweep_dir / 'report'} ({len(df)} rows)")   # always the last line
    return FAILED if code else OK


register(Verb("run", "run an experiment or a sweep (-m); Hydra's flags work as in any Hydra app",
              _run_args, cmd_run, usage=RUN_USAGE, add_help=False,
              description="Run an experiment (Hydra override syntax) or, with -m, a sweep.\n"
                          "Hydra's flags keep Hydra's meaning; --help lists config groups and options.",
              epilog="examples:\n  motorlab run experiment=toy\n  motorlab run --cfg job experiment=toy\n"
                     "  motorlab run -m experiment=toy learner=knn,rf\n"
                     "  motorlab run -m experiment=toy hydra/sweeper=optuna objective=error_cm "
                     "'learner.n_neighbors=int(interval(1,20))'\n\n" + EXIT_CODES))

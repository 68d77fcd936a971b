"""``motorlab`` command line.

Every verb is one :class:`Verb`: a function that adds its arguments to an argparse parser and a
function that runs it with the parsed namespace and returns the exit code. Adding a verb is one
``register(Verb(...))`` call (see the bottom of this module). ``run`` hands Hydra's own flags to
Hydra (``--help``, ``--cfg``, ``-cd``, ``-sc`` …) with Hydra's meaning.
"""
from __future__ import annotations

import argparse
import datetime
import json
import logging
import os
import sys
import tempfile
import traceback
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

log = logging.getLogger("motorlab")

#: Exit codes (documented in ``motorlab --help`` and the README).
OK, FAILED, USAGE, INTERRUPTED, CLOSED_PIPE = 0, 1, 2, 130, 141

EXIT_CODES = """exit codes:
  0    success
  1    failure: a job or stage failed, verify found bad entries, an internal error
  2    usage or config error (bad option, unknown config key/value, experiment not found)
  130  interrupted (Ctrl-C)
  141  the reader of the output went away (e.g. `| head`); nothing is printed"""

ENV_VARS = """environment:
  MOTORLAB_STORE        store directory (default: artifacts/ beside the code)
  MOTORLAB_CONF         Motorlab's config directory (default: conf/ beside the code)
  MOTORLAB_PACK_KEY     HMAC key (>= 16 characters) for export --sign / import --require-signature
  MOTORLAB_IMPORT_MAX_BYTES   total size a pack may unpack to (default 1 GiB)
  MOTORLAB_PROGRESS     0: no progress output; bar / lines: force tqdm bars / plain lines
                        (default: bars on a terminal, periodic lines otherwise)
  MOTORLAB_LOG          file for full tracebacks of errors outside a job
                        (default: <tmp>/motorlab-<user>.log; a job's go to its own log)
  MOTORLAB_STRICT       1: a bad cached entry is an error instead of being recomputed
  MOTORLAB_READONLY     fail: a read-only store is an error instead of a warning
  MOTORLAB_NO_LOCKS     1: no leases (correctness does not depend on them)
  MOTORLAB_COUNTER_DIR  tests: append one line per executed stage to DIR/executions.log
  MOTORLAB_REMOTE_TIMEOUT   seconds to connect to a remote store (default 5)
  MOTORLAB_REMOTE_WORKERS   parallel transfers of push / pull (default 16)
  AWS_ENDPOINT_URL, AWS_*, GOOGLE_APPLICATION_CREDENTIALS   remote credentials (never stored)
  MOTORLAB_SLURM_PARTITION, RAY_ADDRESS   used by the cluster launcher presets
  HYDRA_FULL_ERROR      1: Hydra prints full stack traces"""


class UsageError(Exception):
    """A bad command line or config: one line on stderr, exit 2."""


# -- errors -------------------------------------------------------------------------------------
def _user_error_types() -> tuple[type, ...]:
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from motorlab.pipeline.graph import GraphError
    from motorlab.pipeline.pack import PackError
    from motorlab.pipeline.project import ProjectError
    from motorlab.pipeline.safepath import UnsafePath
    from motorlab.pipeline.schema import ConfigError
    from motorlab.pipeline.store import StoreError

    return (UsageError, ConfigError, GraphError, HydraException, OmegaConfBaseException,
            UnsafePath, StoreError, PackError, ProjectError)


def _message(e: BaseException) -> str:
    """The whole message (Hydra's hints included: every available option, "add --multirun")."""
    text = str(e).strip() or type(e).__name__
    from motorlab.pipeline.graph import GraphError
    from motorlab.pipeline.schema import ConfigError

    cause = e.__cause__ or e.__context__
    if cause is not None and str(cause).strip() and str(cause).strip() not in text \
            and type(e).__name__ == "ConfigCompositionException":
        text += "\n" + str(cause).strip()
    if isinstance(e, (ConfigError, GraphError, UsageError)):
        return text
    if type(e).__module__.startswith(("hydra", "omegaconf")):
        return text
    return f"{type(e).__name__}: {text}"


def error_log() -> Path:
    env = os.environ.get("MOTORLAB_LOG")
    if env:
        return Path(env)
    user = os.environ.get("USER") or str(os.getuid()) if hasattr(os, "getuid") else "user"
    return Path(tempfile.gettempdir()) / f"motorlab-{user}.log"


def _log_traceback(e: BaseException, path: Path | None = None) -> Path | None:
    path = path or error_log()
    try:
        with open(path, "a") as f:
            f.write(f"--- {datetime.datetime.now().isoformat(timespec='seconds')} motorlab "
                    f"{' '.join(sys.argv[1:])}\n" + "".join(traceback.format_exception(e)))
        return path
    except OSError:
        return None


def _err(msg: str, code: int = USAGE, logpath: str | Path | None = None) -> int:
    lines = str(msg).splitlines() or [""]
    first = f"motorlab: error: {lines[0]}"
    rest = lines[1:]
    if logpath and not rest:
        first += f" (log: {logpath})"
    print("\n".join([first] + rest) + (f"\n(log: {logpath})" if logpath and rest else ""), file=sys.stderr)
    return code


def fail(e: BaseException) -> int:
    """One clear message for an exception: exit 2 for user errors, 1 (traceback logged) otherwise."""
    if isinstance(e, _user_error_types()):
        return _err(_message(e), USAGE)
    return _err(_message(e), FAILED, _log_traceback(e))


# -- logging ------------------------------------------------------------------------------------
def _setup_logging(level: int = 0) -> None:
    """-q (level -1): warnings only; default: warnings; -v (level 1): info; -vv: debug."""
    lvl = {-1: logging.ERROR, 0: logging.WARNING, 1: logging.INFO}.get(level, logging.DEBUG)
    root = logging.getLogger()
    if not root.handlers:
        logging.basicConfig(level=lvl, stream=sys.stderr,
                            format="[%(asctime)s][%(name)s][%(levelname)s] - %(message)s")
    else:
        root.setLevel(lvl)


# -- verbs --------------------------------------------------------------------------------------
@dataclass
class Verb:
    name: str
    help: str                                            # one line for `motorlab --help`
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    description: str = ""
    epilog: str = ""
    usage: str | None = None
    add_help: bool = True     # False: the verb handles -h/--help itself (run hands it to Hydra)


VERBS: dict[str, Verb] = {}


def register(verb: Verb) -> Verb:
    VERBS[verb.name] = verb
    return verb


def _parser(verb: Verb) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"motorlab {verb.name}", description=verb.description or verb.help,
                                epilog=verb.epilog or None, usage=verb.usage, allow_abbrev=False,
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                add_help=verb.add_help)
    verb.add_arguments(p)
    return p


def _verbosity(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("-q", "--quiet", action="store_true", help="print only errors and the result")
    g.add_argument("-v", "--verbose", action="count", default=0,
                   help="more output: each stage as it runs (-vv: debug)")


def _level(a: argparse.Namespace) -> int:
    return -1 if getattr(a, "quiet", False) else int(getattr(a, "verbose", 0) or 0)


OVERRIDES_HELP = ("Hydra overrides, e.g. experiment=toy learner=rf seed=3 "
                  "(with -m, comma lists and ranges sweep: learner=knn,rf)")


def _overrides_args(p: argparse.ArgumentParser, multirun: bool = True) -> None:
    if multirun:
        p.add_argument("-m", "--multirun", action="store_true",
                       help="the overrides describe a sweep: cover every job of it")
    p.add_argument("-cd", "--config-dir", metavar="DIR",
                   help="an extra config directory on the search path (e.g. your own experiments)")
    p.add_argument("-cp", "--config-path", metavar="DIR",
                   help="the primary config directory instead of Motorlab's conf/ (relative to the working directory)")
    p.add_argument("-cn", "--config-name", metavar="NAME", help="the primary config's name (default: config)")
    p.add_argument("overrides", nargs="*", metavar="OVERRIDE", help=OVERRIDES_HELP)


# -- composition over a command line's jobs ------------------------------------------------------
def _source(a: argparse.Namespace):
    from motorlab.pipeline.compose import Source

    extra: tuple[str, ...] = ()
    if getattr(a, "config_dir", None):
        d = Path(a.config_dir).absolute()
        if not d.is_dir():
            raise UsageError(f"--config-dir {a.config_dir}: not a directory")
        extra = (f"file://{d}",)
    primary = None
    if getattr(a, "config_path", None):
        primary = str(Path(a.config_path).absolute())
        if not Path(primary).is_dir():
            raise UsageError(f"--config-path {a.config_path}: not a directory")
    return Source(primary=primary, name=getattr(a, "config_name", None) or "config", extra=extra)


def _require_overrides(a: argparse.Namespace, verb: str) -> None:
    """A bare verb (no overrides, default config) is a usage error naming the experiments."""
    if a.overrides or getattr(a, "config_name", None) or getattr(a, "config_path", None):
        return
    from motorlab.pipeline.compose import group_options

    try:
        opts = group_options("experiment", _source(a))
    except Exception:
        opts = []
    raise UsageError(f"{verb}: no experiment selected; give experiment=NAME "
                     f"(available: {', '.join(opts) or '?'})")


def _parse_overrides(overrides: list[str]) -> list[Any]:
    from hydra.core.override_parser.overrides_parser import OverridesParser

    return OverridesParser.create().parse_overrides(overrides)


def _sweeper_target(overrides: list[str], source) -> tuple[str, dict]:
    """The selected sweeper's ``_target_`` and its ``params`` (from the composed hydra node)."""
    from omegaconf import OmegaConf

    from motorlab.pipeline.compose import compose

    cfg = compose(overrides, source, with_hydra=True)
    params = OmegaConf.select(cfg, "hydra.sweeper.params", default=None)
    return (str(OmegaConf.select(cfg, "hydra.sweeper._target_", default="") or ""),
            OmegaConf.to_container(params) if params is not None else {})


def _representative(o) -> str:
    """One value of a sweep override (the first choice, the start of a range or interval)."""
    from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, RangeSweep

    v = o.value()
    key = o.get_key_element()
    if isinstance(v, (ChoiceSweep, RangeSweep)):
        return f"{o.get_key_element()}={next(o.sweep_string_iterator())}"
    if isinstance(v, IntervalSweep):
        start = v.start
        if "int" in (getattr(v, "tags", None) or set()) or (float(v.start).is_integer() and float(v.end).is_integer()
                                                           and isinstance(v.start, int)):
            start = int(start)
        return f"{key}={start}"
    return o.input_line


def expand_jobs(overrides: list[str], multirun: bool, source) -> tuple[list[list[str]], bool]:
    """Every job's overrides and whether that list is the whole sweep.

    The basic sweeper's sweeps (``a=1,2``, ``range``, ``glob``, and ``hydra.sweeper.params``) are
    expanded like Hydra does, as a cartesian product. Another sweeper (Optuna, …) chooses its trials
    itself: one representative job (first choice, start of each interval) stands in for the study,
    and every trial is validated when it runs."""
    user = [o for o in overrides if not o.lstrip("+~").startswith("hydra")]
    hydra_ov = [o for o in overrides if o.lstrip("+~").startswith("hydra")]
    if not multirun:
        return [overrides], True
    parsed = _parse_overrides(user)
    fixed = [o.input_line for o in parsed if not o.is_sweep_override()]
    sweeps = [o for o in parsed if o.is_sweep_override()]
    target, params = _sweeper_target(fixed + hydra_ov, source)
    basic = target in ("", "hydra._internal.core_plugins.basic_sweeper.BasicSweeper")
    if not basic:
        return [fixed + [_representative(o) for o in sweeps] + hydra_ov], False
    given = {o.key_or_group for o in parsed}
    extra = [f"{k}={v}" for k, v in (params or {}).items() if k not in given]
    if extra:
        more = _parse_overrides(extra)
        fixed += [o.input_line for o in more if not o.is_sweep_override()]
        sweeps += [o for o in more if o.is_sweep_override()]
    import itertools

    from hydra.core.override_parser.types import IntervalSweep

    for o in sweeps:
        if isinstance(o.value(), IntervalSweep):
            raise UsageError(f"{o.input_line}: the basic sweeper cannot enumerate an interval; give a list "
                             "or range(...), or a sampling sweeper (hydra/sweeper=optuna)")
    lists = [[f"{o.get_key_element()}={v}" for v in o.sweep_string_iterator()] for o in sweeps]
    return [fixed + list(combo) + hydra_ov for combo in itertools.product(*lists)] if lists \
        else [fixed + hydra_ov], True


def build_jobs(a: argparse.Namespace) -> list[tuple[list[str], tuple]]:
    """Compose, validate and build every job of the command line: [(overrides, (graph, engine, targets))]."""
    from motorlab.pipeline.app import build, compose, to_plain

    source = _source(a)
    jobs, _ = expand_jobs(list(a.overrides), bool(getattr(a, "multirun", False)), source)
    out = []
    done = getattr(a, "composed", None) or {}   # configs composed already (push / pull)
    for job in jobs:
        user = [o for o in job if not o.lstrip("+~").startswith("hydra")]
        plain = done.get(tuple(job)) or to_plain(compose(job, source))
        out.append((user, build(plain, user, source)))
    return out


def prevalidate(overrides: list[str], multirun: bool, source=None) -> int:
    """Compose and validate every job's config; returns the number of jobs (0: the sweeper
    decides). Raises on error."""
    from motorlab.pipeline.app import Source, build, compose, to_plain

    source = source or Source()
    try:
        jobs, complete = expand_jobs(overrides, multirun, source)
        for i, job in enumerate(jobs):
            user = [o for o in job if not o.lstrip("+~").startswith("hydra")]
            build(to_plain(compose(job, source)), user, source)
            if i == 0:
                _check_output_dir(job, multirun, source)
    except UnicodeDecodeError as e:
        raise _not_text(e, overrides, source) from None
    return len(jobs) if complete else 0


def _check_output_dir(job: list[str], multirun: bool, source) -> None:
    """``hydra.run.dir`` (``hydra.sweep.dir`` for -m) must be a directory that can be created,
    before anything runs (else Hydra fails with a raw traceback once the job starts)."""
    from omegaconf import OmegaConf

    from motorlab.pipeline.compose import compose
    from motorlab.pipeline.safepath import check_creatable_dir

    key = "sweep.dir" if multirun else "run.dir"
    try:
        d = OmegaConf.select(compose(job, source, with_hydra=True).hydra, key, throw_on_missing=True)
    except Exception:   # not resolvable outside a run (a custom resolver): Hydra will say
        return
    if d:
        check_creatable_dir(str(d), f"hydra.{key}")


def _not_text(e: UnicodeDecodeError, overrides: list[str], source) -> Exception:
    """A config file that is not UTF-8 text, named (Hydra's own error names no file)."""
    from motorlab.pipeline import paths
    from motorlab.pipeline.compose import user_searchpath
    from motorlab.pipeline.safepath import first_non_utf8
    from motorlab.pipeline.schema import ConfigError

    dirs = [source.primary or str(paths.conf_dir())]
    for entry in list(source.extra) + list(paths.project_search_path()) + user_searchpath(overrides):
        if entry.startswith("file://"):
            dirs.append(entry[len("file://"):])
    for d in dirs:
        bad = first_non_utf8(d) if Path(d).is_dir() else None
        if bad is not None:
            return ConfigError(f"{bad}: not a YAML text file (not UTF-8: {e.reason} at byte {e.start}); "
                               "config files must be UTF-8 YAML")
    return ConfigError(f"a config file is not UTF-8 text ({e.reason} at byte {e.start})")


# -- run ------------------------------------------------------------------------------------------
RUN_USAGE = "motorlab run [-m] [Hydra flags] [-q | -v] [OVERRIDE ...]"
NO_JOB_FLAGS = ("help", "hydra_help", "version", "cfg", "info", "shell_completion")


def _run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("-h", "--help", action="store_true",
                   help="the application's help: config groups and their options, the config (Hydra's --help)")
    p.add_argument("--hydra-help", action="store_true", help="Hydra's own help (its flags and config)")
    p.add_argument("--version", action="store_true", help="show Hydra's version and exit")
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

    from motorlab.pipeline.paths import conf_dir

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

        from motorlab.pipeline.app import run_job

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
    from motorlab.pipeline.compose import with_searchpath

    overrides = with_searchpath(list(a.overrides))
    runs_job = not any(getattr(a, f) for f in NO_JOB_FLAGS)
    _setup_logging(_level(a))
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
    from motorlab.pipeline.app import MotorlabCallback

    MotorlabCallback.last_sweep, MotorlabCallback.last_report = {}, None
    code = _hydra(_hydra_argv(a, overrides), _job_task(failed_single))
    if failed_single:
        return _err(failed_single["msg"], failed_single["code"], failed_single["log"])
    if a.multirun and MotorlabCallback.last_sweep:
        _gather_remote_records(a)   # issue 17: jobs with private stores share only the remote
        return _finish_sweep(code, n_jobs)
    if code == OK and MotorlabCallback.last_report:
        print(f"report: {MotorlabCallback.last_report}")   # always the last line
    return FAILED if code else OK


def _gather_remote_records(a: argparse.Namespace) -> None:
    """With ``remote.push`` the sweep's job records went to the remote (each job may have had a
    private store): copy them into the store the sweep table is built from."""
    from motorlab.pipeline import remote as rm
    from motorlab.pipeline.app import MotorlabCallback, make_store
    from motorlab.pipeline.compose import compose, to_plain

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
    from motorlab.pipeline.app import MotorlabCallback, finish_sweep, make_store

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


# -- plan / key / pin / export --------------------------------------------------------------------
def _plan_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true",
                   help='print {"stages": [{"stage", "key", "status", "reason"}, ...]} and nothing else on stdout')
    g = p.add_mutually_exclusive_group()
    g.add_argument("--dot", action="store_true",
                   help="print the stage graph as Graphviz DOT (fan-outs grouped; cached / to run and why)")
    g.add_argument("--mermaid", action="store_true", help="print the stage graph as a Mermaid flowchart")
    p.add_argument("-r", "--remote", metavar="NAME",
                   help="mark stages this remote holds as 'remote' (default: the config's remote when remote.pull)")
    _verbosity(p)
    _overrides_args(p)


def cmd_plan(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    try:
        _require_overrides(a, "plan")
        jobs = build_jobs(a)
        if a.dot or a.mermaid:   # the stage graph of one job (issue 16)
            if len(jobs) > 1:
                raise UsageError(f"--dot/--mermaid draw one job's graph; this sweep has {len(jobs)} jobs "
                                 "(drop -m or sweep a single value)")
            from motorlab.pipeline.drawgraph import to_dot, to_mermaid

            graph, engine, targets = jobs[0][1]
            print((to_dot if a.dot else to_mermaid)(graph, engine.plan(targets)))
            return OK
        items: list[dict[str, Any]] = []
        earlier: dict[str, dict[str, Any]] = {}   # key -> item: a stage shared with an earlier job is listed once
        for i, (_, (graph, engine, targets)) in enumerate(jobs):
            mine: dict[str, dict[str, Any]] = {}
            for item in engine.plan(targets):
                if item.key in earlier:
                    if i not in earlier[item.key]["jobs"]:
                        earlier[item.key]["jobs"].append(i)
                    continue
                it = dict(item.as_json(), jobs=[i])
                items.append(it)
                mine.setdefault(item.key, it)
            earlier.update(mine)
        _mark_remote(a, jobs, items)
    except Exception as e:
        return fail(e)
    if not a.multirun:
        for it in items:
            it.pop("jobs")
    if a.json:
        out: dict[str, Any] = {"stages": items}
        if a.multirun:
            out["jobs"] = [{"job": i, "overrides": ov} for i, (ov, _) in enumerate(jobs)]
        print(json.dumps(out, indent=1))
        return OK
    if a.multirun:
        for i, (ov, _) in enumerate(jobs):
            print(f"job {i}: {' '.join(ov)}")
    for it in items:
        jobs_col = f"  jobs {','.join(map(str, it['jobs']))}" if a.multirun else ""
        print(f"{it['status']:6s} {it['stage']:40s} {it['key'][:12]}  {it['reason']}{jobs_col}")
    return OK


def _mark_remote(a: argparse.Namespace, jobs, items: list[dict[str, Any]]) -> None:
    """Stages to run that the remote holds get status "remote" (only when a remote is asked
    for with -r or configured with remote.pull)."""
    remote = None
    if getattr(a, "remote", None):
        from motorlab.pipeline.remote import resolve

        remote = resolve(a.remote)
    else:
        cache = getattr(jobs[0][1][1].store, "remote", None) if jobs else None
        remote = cache.remote if cache is not None and cache.pull_on else None
    todo = [it for it in items if it["status"] == "run"]
    if remote is None or not todo:
        return
    remote.check()
    held = remote.has_manifests([it["key"] for it in todo])
    for it in todo:
        if it["key"] in held:
            it["status"], it["reason"] = "remote", f"on remote {remote.name}"


register(Verb("plan", "per stage: cached or will run, and why (-m: every job of a sweep, shared stages once)",
              _plan_args, cmd_plan, epilog=EXIT_CODES))


def _all_keys(a: argparse.Namespace) -> list[str]:
    keys: list[str] = []
    for _, (graph, engine, targets) in build_jobs(a):
        for n in graph.needed(targets):
            k = engine.key(n)
            if k not in keys:
                keys.append(k)
    return keys


def _key_args(p: argparse.ArgumentParser) -> None:
    _verbosity(p)
    _overrides_args(p)


def cmd_key(a: argparse.Namespace) -> int:
    """One digest of all plan keys: a CI cache key."""
    import hashlib

    _setup_logging(_level(a))
    try:
        _require_overrides(a, "key")
        keys = _all_keys(a)
    except Exception as e:
        return fail(e)
    print(hashlib.sha256("\n".join(keys).encode()).hexdigest())
    return OK


register(Verb("key", "one digest of every stage key of a run or (-m) a whole sweep: a CI cache key",
              _key_args, cmd_key, epilog=EXIT_CODES))


def _pin_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", metavar="NAME", help="the pin's name (stored as <store>/pins/NAME)")
    _verbosity(p)
    _overrides_args(p, multirun=False)


def cmd_pin(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.safepath import UnsafePath, check_name
    from motorlab.pipeline.store import StoreError

    try:
        check_name(a.name, "pin name")
        jobs = build_jobs(a)
        graph, engine, targets = jobs[0][1]
        keys = [engine.key(n) for n in graph.needed(targets)]
        engine.store.require("pin", create=True)
        engine.store.write_pin(a.name, keys)
    except (UnsafePath, StoreError) as e:
        return _err(str(e))
    except Exception as e:
        return fail(e)
    print(f"pinned {len(keys)} keys as {a.name}")
    return OK


register(Verb("pin", "pin the keys of a run (GC roots: kept by gc)", _pin_args, cmd_pin, epilog=EXIT_CODES))


def _export_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--to", required=True, metavar="FILE", help="pack file to write (.tar.gz)")
    p.add_argument("--sign", action="store_true",
                   help="add an HMAC-SHA256 signature with the key in $MOTORLAB_PACK_KEY")
    _verbosity(p)
    _overrides_args(p)


def cmd_export(a: argparse.Namespace) -> int:
    from motorlab.pipeline import canonical
    from motorlab.pipeline.app import to_plain  # noqa: F401
    from motorlab.pipeline.pack import export, pack_key
    from motorlab.pipeline.safepath import output_file

    _setup_logging(_level(a))
    try:
        _require_overrides(a, "export")
        dest = output_file(a.to, "export --to")
        key = pack_key("export --sign") if a.sign else None
        keys: list[str] = []
        missing: list[str] = []
        for _, (graph, engine, targets) in build_jobs(a):
            for n in graph.needed(targets):
                k = engine.key(n)
                if k not in keys:
                    keys.append(k)
                    if engine.store.manifest(k) is None:
                        missing.append(n)
            if graph.report:
                rk = canonical.digest({"render_of": engine.key(graph.report),
                                       "name": graph_name(engine), "v": 1})
                if rk not in keys:
                    keys.append(rk)
        info = export(engine.store, keys, dest, key=key)
    except Exception as e:
        return fail(e)
    print(f"exported {info['entries']} entries ({info['files']} files, {info['bytes'] / 1e6:.1f} MB) to {a.to}"
          + (" (signed)" if a.sign else "")
          + (f"; {len(missing)} stage(s) not in the store: {', '.join(missing)}" if missing else ""))
    return OK


def graph_name(engine) -> str:
    """The experiment name a report rendering is keyed by (the engine's scope)."""
    return engine.scope or "run"


register(Verb("export", "pack the store entries a run or (-m) a whole sweep needs (for CI caches)",
              _export_args, cmd_export, epilog=EXIT_CODES))


# -- remote / push / pull (issue 17: a remote store on fsspec) -------------------------------------
def _remote_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=["add", "list", "remove", "verify"],
                   help="add NAME URL | list | remove NAME | verify [NAME] (re-hash every entry on the remote)")
    p.add_argument("args", nargs="*", metavar="ARG",
                   help="NAME and URL (s3://bucket/prefix, gs://bucket/prefix, file:///path)")
    p.add_argument("--default", action="store_true", help="with add: make this the default remote")
    _verbosity(p)


def cmd_remote(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline import remote as rm

    want = {"add": (2, 2), "list": (0, 0), "remove": (1, 1), "verify": (0, 1)}[a.action]
    if not want[0] <= len(a.args) <= want[1]:
        return _err({"add": "remote add needs NAME URL", "list": "remote list takes no arguments",
                     "remove": "remote remove needs NAME", "verify": "remote verify takes at most NAME"}[a.action])
    if a.default and a.action != "add":
        return _err("--default goes with remote add")
    try:
        if a.action == "add":
            path = rm.add_remote(a.args[0], a.args[1], default=a.default)
            print(f"remote {a.args[0]} -> {a.args[1]} (in {path})")
        elif a.action == "remove":
            path = rm.remove_remote(a.args[0])
            print(f"removed remote {a.args[0]} (from {path})")
        elif a.action == "list":
            cfg = rm.read_config()
            for name, url in cfg["remotes"].items():
                print(f"{name}\t{url}{'  (default)' if name == cfg['default'] else ''}")
        else:
            r = rm.resolve(a.args[0] if a.args else None)
            r.check()
            n, problems = r.verify()
            for line in problems:
                print(f"BAD {line}")
            print(f"checked {n} entries on remote {r.name} ({r.url}): {len(problems)} bad")
            return FAILED if problems else OK
    except (rm.RemoteError, ValueError) as e:
        return _err(str(e))
    return OK


register(Verb("remote", "remote stores: remote add NAME URL | remote list | remote remove NAME",
              _remote_args, cmd_remote, epilog="examples:\n  motorlab remote add lab s3://lab-bucket/motorlab\n"
              "  motorlab remote add share file:///mnt/share/motorlab --default\n"
              "  motorlab push -r lab experiment=toy\n\n"
              "Credentials are never stored: s3fs/gcsfs read AWS_* / ~/.aws / gcloud as usual\n"
              "(AWS_ENDPOINT_URL points s3:// at an S3-compatible server).\n\n" + EXIT_CODES))


def _transfer_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("-r", "--remote", metavar="NAME",
                   help="the remote (default: the config's remote.name / remote.url, else the default remote)")
    _verbosity(p)
    _overrides_args(p)


def _job_remote(a: argparse.Namespace, verb: str):
    """The remote of a push/pull, resolved — and checked before anything is built or written,
    unless this is a pull into an existing store (then only if something must be fetched: a
    cached pull asks the remote nothing)."""
    from motorlab.pipeline import remote as rm
    from motorlab.pipeline.compose import compose, to_plain
    from motorlab.pipeline.paths import default_store

    jobs, _ = expand_jobs(list(a.overrides), bool(getattr(a, "multirun", False)), _source(a))
    plain = to_plain(compose(jobs[0], _source(a)))
    a.composed = {tuple(jobs[0]): plain}     # build_jobs reuses it
    if a.remote:
        r = rm.resolve(a.remote)
    else:
        block = plain.get("remote") or {}
        rm.check_block(block)
        r = rm.resolve(block.get("name"), block.get("url"))
    from motorlab.pipeline.store import Store

    local = Store(Path(plain["store"]) if plain.get("store") else default_store())
    if verb == "push" or local.kind() not in ("store", "legacy"):
        r.check(create=verb == "push")
    return r


def _entry_keys(a: argparse.Namespace) -> tuple[list[str], list[str], Any]:
    """Every store key a run (or sweep) needs, with its report rendering — what export packs."""
    from motorlab.pipeline import canonical

    keys: list[str] = []
    names: dict[str, str] = {}
    engine = None
    for _, (graph, engine, targets) in build_jobs(a):
        for n in graph.needed(targets):
            k = engine.key(n)
            if k not in keys:
                keys.append(k)
                names[k] = n
        if graph.report:
            rk = canonical.digest({"render_of": engine.key(graph.report), "name": graph_name(engine), "v": 1})
            if rk not in keys:
                keys.append(rk)
                names[rk] = f"{graph.report}#render"
    return keys, [names[k] for k in keys], engine.store


def cmd_push(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.remote import RemoteError

    try:
        _require_overrides(a, "push")
        r = _job_remote(a, "push")
        keys, names, store = _entry_keys(a)
        from motorlab.pipeline.store import CorruptEntry

        def held(k: str) -> bool:
            try:
                return store.manifest(k) is not None
            except CorruptEntry:
                return True          # push checks it, reports it and does not send it
        local = [k for k in keys if held(k)]
        absent = [n for k, n in zip(keys, names) if k not in local and not n.endswith("#render")]
        res = r.push(store, local)
    except RemoteError as e:
        return _err(str(e))
    except Exception as e:
        return fail(e)
    print(f"pushed {len(res.transferred)} entries ({res.objects} objects, {res.bytes / 1e6:.1f} MB) to remote "
          f"{r.name}; {res.skipped} already there"
          + (f"; {len(res.refused)} bad local entr{'y' if len(res.refused) == 1 else 'ies'} not sent" if res.refused else "")
          + (f"; {len(absent)} stage(s) not in the local store: {', '.join(absent)}" if absent else ""))
    return FAILED if res.refused else OK


def cmd_pull(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.remote import RemoteError

    try:
        _require_overrides(a, "pull")
        r = _job_remote(a, "pull")
        keys, names, store = _entry_keys(a)
        res = r.pull(store, keys)
    except RemoteError as e:
        return _err(str(e))
    except Exception as e:
        return fail(e)
    for k, why in res.refused.items():
        print(f"motorlab: refused {k[:12]} from remote {r.name}: {why} (it will be recomputed)", file=sys.stderr)
    print(f"pulled {len(res.transferred)} entries ({res.objects} objects, {res.bytes / 1e6:.1f} MB) from remote "
          f"{r.name}, every digest verified; {res.skipped} already here"
          + (f"; {len(res.missing)} not on the remote" if res.missing else "")
          + (f"; {len(res.refused)} refused" if res.refused else ""))
    return FAILED if res.refused else OK


register(Verb("push", "send the store entries a run or (-m) a sweep needs to a remote (what it lacks)",
              _transfer_args, cmd_push, epilog=EXIT_CODES))
register(Verb("pull", "fetch the store entries a run or (-m) a sweep needs from a remote, digests verified",
              _transfer_args, cmd_pull, epilog=EXIT_CODES))


# -- verify / gc / show / import (store handling) -----------------------------------------------------
def _store(path: str | None):
    """The store named by --store or MOTORLAB_STORE; StoreError if that path is not a directory."""
    from motorlab.pipeline.paths import default_store
    from motorlab.pipeline.store import Store, StoreError

    p = Path(path) if path else default_store()
    if os.path.lexists(p) and not p.is_dir():
        raise StoreError(f"store {p} is not a directory (check --store / MOTORLAB_STORE)")
    return Store(p)


def _store_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--store", metavar="PATH", help="the store (default: $MOTORLAB_STORE, else artifacts/)")


def _verify_args(p: argparse.ArgumentParser) -> None:
    _store_arg(p)
    p.add_argument("--repair", action="store_true", help="quarantine bad entries (then exit 0)")
    _verbosity(p)


def cmd_verify(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.store import CorruptEntry, StoreError

    try:
        store = _store(a.store)
        kind = store.kind()
        if kind != "store" and kind != "legacy":
            raise StoreError(store.kind_message(kind))
        if a.repair:
            store.require("verify --repair")
    except StoreError as e:
        return _err(str(e))
    bad = 0
    n = 0
    for key in list(store.keys()):
        n += 1
        try:
            store.check(key, full=True)
        except CorruptEntry as e:
            bad += 1
            print(f"BAD {key} stage={e.stage}: {e.reason}")
            if a.repair:
                store.quarantine(key, e.reason)
        except Exception as e:
            bad += 1
            print(f"BAD {key} stage=?: {type(e).__name__}: {e}")
            if a.repair:
                store.quarantine(key, str(e))
    for path, reason in store.anomalies():   # e.g. a directory at an object's path
        bad += 1
        print(f"BAD {path.relative_to(store.root)}: {reason}")
        if a.repair:
            store.quarantine_path(path, reason)
    tmp = store.root / "tmp"
    left = list(tmp.iterdir()) if tmp.is_dir() and not tmp.is_symlink() else []
    print(f"checked {n} entries in {store.root}: {bad} bad{' (quarantined)' if a.repair and bad else ''}; "
          f"{len(left)} temp leftover(s)")
    return 1 if bad and not a.repair else 0


register(Verb("verify", "check every store entry (re-hash); exit 1 if any is bad", _verify_args, cmd_verify,
              epilog=EXIT_CODES))


def _gc_args(p: argparse.ArgumentParser) -> None:
    _store_arg(p)
    p.add_argument("--yes", action="store_true", help="really delete (default: dry run)")
    p.add_argument("--keep-days", type=float, default=30.0, metavar="N",
                   help="run and sweep records newer than N days are roots (default 30)")
    _verbosity(p)


def cmd_gc(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.gc import collect
    from motorlab.pipeline.store import StoreError

    try:
        r = collect(_store(a.store), a.keep_days, a.yes)
    except StoreError as e:
        return _err(f"gc refused, nothing deleted: {e}")
    verb = "removed" if a.yes else "would remove"
    print(f"{verb} {r['entries']} unreachable entr{'y' if r['entries'] == 1 else 'ies'} and {r['objects']} "
          f"object(s), {r['bytes'] / 1e6:.1f} MB; kept {r['kept']} reachable entries"
          + ("" if a.yes else " (dry run; pass --yes)"))
    return 0


register(Verb("gc", "remove entries unreachable from recent runs and pins (dry run unless --yes)",
              _gc_args, cmd_gc, epilog=EXIT_CODES))


def _show_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("what", nargs="?", metavar="KEY|FILE",
                   help="a store key (or unique prefix) or a table file (.parquet/.csv)")
    p.add_argument("--sweep", metavar="ID", help="sweep id (the sweep directory's name): rebuild its table")
    _store_arg(p)
    _verbosity(p)


def cmd_show(a: argparse.Namespace) -> int:
    import pandas as pd

    from motorlab.pipeline.safepath import UnsafePath, check_name
    from motorlab.pipeline.store import CorruptEntry, StoreError

    pd.set_option("display.width", 200)
    pd.set_option("display.max_columns", 50)
    try:
        store = _store(a.store)
    except StoreError as e:
        return _err(str(e))
    if a.sweep:
        from motorlab.pipeline.records import sweep_records, sweep_table

        try:
            check_name(a.sweep, "--sweep")
        except UnsafePath as e:
            return _err(str(e))
        recs = sweep_records(store, a.sweep)
        if not recs:
            return _err(f"no job records for sweep {a.sweep!r} in {store.root}")
        print(sweep_table(recs).to_string(index=False))
        return 0
    if not a.what:
        return _err("show needs a key, a table file, or --sweep ID")
    p = Path(a.what)
    if p.is_dir():  # issue 16 hook: run and sweep directories
        from motorlab.pipeline.runs import RunsError, show_dir

        try:
            print(show_dir(p, store.root))
        except RunsError as e:
            return _err(str(e))
        return 0
    if p.is_file():
        if p.suffix not in (".parquet", ".csv"):
            return _err(f"{p} is not a table file (expected a .csv or .parquet file, a store key, or --sweep ID)")
        try:
            df = pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p)
        except Exception as e:
            first = (str(e).strip().splitlines() or [""])[0][:200]
            return _err(f"cannot read table {p}: {type(e).__name__}: {first}")
        print(df.to_string(index=False))
        return 0
    if p.exists():
        return _err(f"{p} is not a table file (expected a .csv or .parquet file, a store key, or --sweep ID)")
    matches = [k for k in store.keys() if k.startswith(a.what)]
    if len(matches) != 1:
        return _err(f"{a.what!r} matches {len(matches)} store keys in {store.root} (need exactly one)")
    try:
        v = store.load(matches[0])
    except (CorruptEntry, KeyError) as e:
        return _err(f"cannot show {matches[0][:12]}: {e}")
    if isinstance(v, pd.DataFrame):
        print(v.to_string(index=False))
    elif isinstance(v, dict):
        for k, x in v.items():
            if isinstance(x, pd.DataFrame):
                print(f"== {k}\n{x.to_string(index=False)}")
            elif hasattr(x, "shape"):
                print(f"== {k}: array {x.dtype} {x.shape}")
            elif isinstance(x, bytes):
                print(f"== {k}: {len(x)} bytes")
            else:
                print(f"== {k}: {json.dumps(x, default=str)[:500]}")
    else:
        print(v)
    return 0


register(Verb("show", "print a stored table (KEY or FILE), or rebuild a sweep's table (--sweep ID)",
              _show_args, cmd_show, epilog=EXIT_CODES))


def _import_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("pack", metavar="FILE", help="a pack written by motorlab export")
    _store_arg(p)
    p.add_argument("--require-signature", action="store_true",
                   help="refuse a pack without a valid HMAC-SHA256 signature (key in $MOTORLAB_PACK_KEY)")
    p.add_argument("--max-bytes", type=int, default=None, metavar="N",
                   help="refuse a pack whose members add up to more than N bytes "
                        "(default $MOTORLAB_IMPORT_MAX_BYTES, else 1 GiB)")
    _verbosity(p)


def cmd_import(a: argparse.Namespace) -> int:
    _setup_logging(_level(a))
    from motorlab.pipeline.pack import PackError, import_pack
    from motorlab.pipeline.store import StoreError

    try:
        info = import_pack(_store(a.store), Path(a.pack), require_signature=a.require_signature,
                           max_bytes=a.max_bytes)
    except (PackError, StoreError, OSError) as e:
        return _err(f"import refused, nothing imported: {e}")
    print(f"imported {info['entries']} entries ({info['added']} new, {info['objects']} objects), "
          f"all digests verified{' and the signature checked' if info.get('signed') else ''}")
    return 0


register(Verb("import", "unpack a pack after verifying every digest (all or nothing)", _import_args, cmd_import,
              epilog=EXIT_CODES))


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
    from motorlab.pipeline.runs import RunsError, format_runs, list_runs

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
    from motorlab.pipeline.runs import RunsError, compare
    from motorlab.pipeline.safepath import UnsafePath, check_name

    try:
        check_name(a.name, "--name")
        df = compare(_store(a.store).root, a.runs, experiment=a.experiment, last=a.last, sort=a.sort)
    except (RunsError, UnsafePath) as e:
        return _err(str(e))
    if a.out:
        from motorlab.pipeline.report_files import write_table

        files = write_table(df, Path(a.out), a.name)
        print(f"comparison table: {', '.join(map(str, files))} ({len(df)} rows)", file=sys.stderr)
    import pandas as pd

    with pd.option_context("display.width", 200, "display.max_columns", 50):
        print(df.to_string(index=False))
    return OK


register(Verb("compare", "one table across runs, sweeps or an experiment's last N jobs",
              _compare_args, cmd_compare, epilog=EXIT_CODES))


# -- new: a project scaffold ------------------------------------------------------------------------
def _new_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("directory", metavar="DIR", help="the project directory to create (must not exist or be empty)")
    p.add_argument("--package", metavar="NAME", help="import name of the project's code (default: from DIR)")
    _verbosity(p)


def cmd_new(a: argparse.Namespace) -> int:
    """Scaffold a project (pipeline/scaffold.py)."""
    from motorlab.pipeline.scaffold import ScaffoldError, new_project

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


# -- the top level --------------------------------------------------------------------------------
def version() -> str:
    from importlib.metadata import PackageNotFoundError, version as v

    def ver(name: str) -> str:
        try:
            return v(name)
        except PackageNotFoundError:
            return "?"

    return f"motorlab {ver('motorlab')} (hydra-core {ver('hydra-core')}, Python {sys.version.split()[0]})"


def usage() -> str:
    width = max(len(n) for n in VERBS) + 2
    verbs = "\n".join(f"  {n:{width}s}{v.help}" for n, v in VERBS.items())
    return (f"usage: motorlab [--version] [--help] COMMAND [options] [overrides]\n\n"
            f"Declarative, cached experiment pipelines (Hydra configs; see `motorlab run --help`).\n\n"
            f"commands:\n{verbs}\n\n`motorlab COMMAND --help` explains every option of a command.\n"
            f"Shell completion: eval \"$(motorlab run -sc install=bash)\" (or zsh, fish).\n\n"
            f"{EXIT_CODES}\n\n{ENV_VARS}\n")


def _complete(argv: list[str]) -> int:
    """``motorlab -sc query=SHELL`` (what an installed completion script calls): complete the
    command name, or hand the line without the command to Hydra's completion of ``run``."""
    line = os.environ.get("COMP_LINE", "")
    words = line.split(" ")
    rest = words[1:]
    if len(rest) <= 1:   # completing the command itself
        print(" ".join(n for n in VERBS if n.startswith(rest[0] if rest else "")))
        return OK
    kept = [w for w in rest[1:-1] if w and not w.startswith("-")]   # drop the verb and flags
    os.environ["COMP_LINE"] = " ".join(["motorlab"] + kept + [rest[-1]])
    os.environ["COMP_POINT"] = str(len(os.environ["COMP_LINE"]))
    _setup_logging(-1)
    return _hydra(["--shell-completion", argv[1] if len(argv) > 1 else "query=bash"], lambda cfg: None)


def _dispatch(argv: list[str]) -> int:
    if not argv:
        print(usage(), file=sys.stderr)
        return USAGE
    first = argv[0]
    if first in ("-h", "--help", "help"):
        print(usage())
        return OK
    if first == "--version":
        print(version())
        return OK
    if first in ("-sc", "--shell-completion"):
        if len(argv) > 1 and argv[1].startswith("query="):
            return _complete(argv)
        argv = ["run"] + argv
        first = "run"
    verb = VERBS.get(first)
    if verb is None:
        return _err(f"unknown command {first!r} (commands: {', '.join(VERBS)}; see motorlab --help)")
    parser = _parser(verb)
    try:
        a = parser.parse_intermixed_args(argv[1:])
    except SystemExit as e:   # argparse: --help (0) or a usage error (2), message already printed
        return int(e.code or 0) if not isinstance(e.code, str) else USAGE
    try:
        return verb.run(a)
    except (KeyboardInterrupt, BrokenPipeError):
        raise
    except Exception as e:
        return fail(e)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        code = _dispatch(argv)
        sys.stdout.flush()
        return code
    except KeyboardInterrupt:
        print("motorlab: interrupted", file=sys.stderr)
        return INTERRUPTED
    except BrokenPipeError:
        return _closed_pipe()
    except Exception as e:   # an internal error: one line, the traceback to the log file
        return fail(e)


def _closed_pipe() -> int:
    """The reader went away (``| head``): no traceback, and no second error when Python flushes."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return CLOSED_PIPE


if __name__ == "__main__":
    sys.exit(main())

"""The command line's shared parts: exit codes and one-line errors, logging, the verb registry,
and composing a command line's jobs (sweeps expanded, pre-validation)."""
from __future__ import annotations

import argparse
import datetime
import logging
import os
import sys
import tempfile
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, cast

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

    from motorlab.pipeline.config.schema import ConfigError
    from motorlab.pipeline.core.project import ProjectError
    from motorlab.pipeline.core.safepath import UnsafePath
    from motorlab.pipeline.engine.graph import GraphError
    from motorlab.pipeline.store.pack import PackError
    from motorlab.pipeline.store.store import StoreError

    return (UsageError, ConfigError, GraphError, HydraException, OmegaConfBaseException,
            UnsafePath, StoreError, PackError, ProjectError)


def _message(e: BaseException) -> str:
    """One line where Motorlab knows better (an unknown option or key names the group or
    node, what it has and the nearest match; code errors name their file and line), else the whole
    message (Hydra's other hints included, e.g. "add --multirun")."""
    from motorlab.pipeline.config import hints

    if type(e).__module__.startswith("hydra"):
        line = hints.explain(e, hints.config_groups() if "Could not override" in str(e) else ())
        if line:
            return line
    if isinstance(e, SyntaxError):
        from motorlab.pipeline.core.errors import code_error

        return code_error(e)
    text = str(e).strip() or type(e).__name__
    from motorlab.pipeline.config.schema import ConfigError
    from motorlab.pipeline.engine.graph import GraphError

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


def version() -> str:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as v

    def ver(name: str) -> str:
        try:
            return v(name)
        except PackageNotFoundError:
            return "?"

    return f"motorlab {ver('motorlab')} (hydra-core {ver('hydra-core')}, Python {sys.version.split()[0]})"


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
    store_arg(p)
    p.add_argument("overrides", nargs="*", metavar="OVERRIDE", help=OVERRIDES_HELP)


def store_arg(p: argparse.ArgumentParser) -> None:
    """``--store DIR``: the same as the override ``store=DIR`` (:func:`store_override`)."""
    p.add_argument("--store", metavar="DIR", dest="store_dir",
                   help="the store for this command (same as the override store=DIR)")


def store_override(a: argparse.Namespace) -> None:
    """Turn ``--store DIR`` into the override ``store=DIR`` (after any the user gave: it wins)."""
    d = getattr(a, "store_dir", None)
    if d:
        a.overrides = list(a.overrides) + [f"store={Path(d).absolute()}"]


# -- composition over a command line's jobs ------------------------------------------------------
def _source(a: argparse.Namespace):
    from motorlab.pipeline.config.compose import Source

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
    from motorlab.pipeline.config.compose import group_options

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

    from motorlab.pipeline.config.compose import compose

    cfg = compose(overrides, source, with_hydra=True)
    params = OmegaConf.select(cfg, "hydra.sweeper.params", default=None)
    return (str(OmegaConf.select(cfg, "hydra.sweeper._target_", default="") or ""),
            cast(dict, OmegaConf.to_container(params)) if params is not None else {})


def _representative(o) -> str:
    """One value of a sweep override (the first choice, the start of a range or interval)."""
    from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, RangeSweep

    v = o.value()
    key = o.get_key_element()
    if isinstance(v, (ChoiceSweep, RangeSweep)):
        return f"{o.get_key_element()}={next(o.sweep_string_iterator())}"
    if isinstance(v, IntervalSweep):
        start, end = v.start, v.end
        assert start is not None and end is not None   # the parser gives an interval both ends
        if "int" in (getattr(v, "tags", None) or set()) or (float(start).is_integer() and float(end).is_integer()
                                                           and isinstance(start, int)):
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
    from motorlab.pipeline.cli.app import build, compose, to_plain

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
    from motorlab.pipeline.cli.app import _PREBUILT, Source, compose, prebuild, to_plain
    from motorlab.pipeline.config.compose import job_config

    source = source or Source()
    _PREBUILT.clear()   # only this command line's builds (a process may run several)
    try:
        jobs, complete = expand_jobs(overrides, multirun, source)
        for i, job in enumerate(jobs):
            user = [o for o in job if not o.lstrip("+~").startswith("hydra")]
            full = compose(job, source, with_hydra=True)   # once: the hydra node, then the job
            out_dir = _output_dir_check(full, multirun, jobs if complete else [job, job]) if i == 0 else None
            prebuild(to_plain(job_config(full)), user, source)
            if out_dir is not None:
                out_dir()
    except UnicodeDecodeError as e:
        raise _not_text(e, overrides, source) from None
    return len(jobs) if complete else 0


def _output_dir_check(full, multirun: bool, jobs: list[list[str]]):
    """``hydra.run.dir`` (``hydra.sweep.dir`` for -m) must be a directory that can be created,
    before anything runs (else Hydra fails with a raw traceback once the job starts); with -m,
    ``hydra.sweep.subdir`` must differ between jobs (config/precheck.py). Read from a config
    composed ``with_hydra`` before the job's config is taken out of it; returns the check, to
    run after validation (a bad config is named before a bad output directory), or None."""
    from omegaconf import OmegaConf

    from motorlab.pipeline.config.precheck import check_sweep_subdir
    from motorlab.pipeline.core.errors import ConfigError
    from motorlab.pipeline.core.safepath import check_creatable_dir

    key = "sweep.dir" if multirun else "run.dir"
    try:
        hcfg = full.hydra
        if multirun:
            sweep = cast(dict[str, Any], OmegaConf.to_container(hcfg.sweep, resolve=False))
            subdir, d = sweep.get("subdir"), OmegaConf.select(hcfg, key, throw_on_missing=True)
        else:
            subdir, d = None, OmegaConf.select(hcfg, key, throw_on_missing=True)
    except ConfigError:
        raise
    except Exception:   # not resolvable outside a run (a custom resolver): Hydra will say
        return None

    def check() -> None:
        try:
            if multirun:
                check_sweep_subdir(subdir, jobs)
        except ConfigError:
            raise
        except Exception:
            return
        if d:
            check_creatable_dir(str(d), f"hydra.{key}")
    return check


def _not_text(e: UnicodeDecodeError, overrides: list[str], source) -> Exception:
    """A config file that is not UTF-8 text, named (Hydra's own error names no file)."""
    from motorlab.pipeline.config.compose import user_searchpath
    from motorlab.pipeline.config.schema import ConfigError
    from motorlab.pipeline.core import paths
    from motorlab.pipeline.core.safepath import first_non_utf8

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

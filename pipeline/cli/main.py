"""``motorlab`` command line.

Every verb is one :class:`~motorlab.pipeline.cli.common.Verb`: a function that adds its
arguments to an argparse parser and a function that runs it with the parsed namespace and returns
the exit code. Adding a verb is one ``register(Verb(...))`` call in the module of its verb family
(``run_cmd``, ``plan_cmds``, ``remote_cmds``, ``store_cmds``, ``results_cmds``, ``new_cmd``).
``run`` hands Hydra's own flags to Hydra (``--help``, ``--cfg``, ``-cd``, ``-sc`` …) with
Hydra's meaning."""
from __future__ import annotations

import os
import sys

# the verb families: importing each registers its verbs
from motorlab.pipeline.cli import new_cmd, plan_cmds, remote_cmds, results_cmds, run_cmd, store_cmds  # noqa: F401,E501
from motorlab.pipeline.cli.common import (
    CLOSED_PIPE,
    ENV_VARS,
    EXIT_CODES,
    INTERRUPTED,
    OK,
    USAGE,
    VERBS,
    _err,
    _parser,
    _setup_logging,
    fail,
    store_override,
    version,
)
from motorlab.pipeline.cli.run_cmd import _hydra


# -- the top level --------------------------------------------------------------------------------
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
    store_override(a)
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

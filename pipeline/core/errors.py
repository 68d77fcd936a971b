"""The errors every layer may raise, so that none imports a higher one to raise them."""
from __future__ import annotations


class ConfigError(ValueError):
    """A config value that cannot work, caught before anything runs (one line: the key, the
    value, what is allowed)."""


class DegenerateDesign(RuntimeError):
    """The training design is degenerate on this plant (``diagnostics.strict: true``): the
    diagnose stage's warning, raised by the runner."""


def code_error(e: BaseException) -> str:
    """Where importing (or parsing) code failed, as ``file:line: message``: a
    ``SyntaxError`` names its own file and line; any other error raised while a module is
    imported is placed at the innermost frame outside Python's import machinery."""
    if isinstance(e, SyntaxError):
        where = f"{e.filename or '<unknown>'}:{e.lineno or '?'}"
        return f"{where}: {type(e).__name__}: {e.msg}"
    import traceback

    frames = [f for f in traceback.extract_tb(e.__traceback__)
              if not f.filename.startswith("<frozen") and "importlib" not in f.filename]
    text = f"{type(e).__name__}: {e}"
    return f"{frames[-1].filename}:{frames[-1].lineno}: {text}" if frames else text

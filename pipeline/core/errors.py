"""The errors every layer may raise, so that none imports a higher one to raise them."""
from __future__ import annotations


class ConfigError(ValueError):
    """A config value that cannot work, caught before anything runs (one line: the key, the
    value, what is allowed)."""


class DegenerateDesign(RuntimeError):
    """The training design is degenerate on this plant (``diagnostics.strict: true``): the
    diagnose stage's warning, raised by the runner."""

"""scikit-learn's parameter-validation helpers: the one place Motorlab imports scikit-learn's
private API (``sklearn.utils._param_validation``), so a scikit-learn release that moves it breaks
one import, with a message, not eleven.

Tested range: scikit-learn ``SUPPORTED`` (the same bounds as ``pyproject.toml``'s dependency;
``tests/engine/test_namespace.py`` holds them equal and checks each name behaves)."""
from __future__ import annotations

import sklearn

SUPPORTED = ("1.6", "1.10")   # >= first, < second


def _version(v: str) -> tuple[int, int]:
    major, minor = v.split(".")[:2]
    return int(major), int("".join(c for c in minor if c.isdigit()) or 0)


try:
    from sklearn.utils._param_validation import (  # noqa: F401 (re-exported)
        Interval,
        InvalidParameterError,
        StrOptions,
        validate_parameter_constraints,
    )
except ImportError as e:   # pragma: no cover - only on an untested scikit-learn
    raise ImportError(f"Motorlab needs scikit-learn >={SUPPORTED[0]},<{SUPPORTED[1]} "
                      f"(found {sklearn.__version__}): {e}") from None

__all__ = ["Interval", "StrOptions", "InvalidParameterError", "validate_parameter_constraints", "SUPPORTED"]

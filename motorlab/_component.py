"""Built on first use: scikit-learn's rule that ``__init__`` only stores its parameters, for
components whose derived state is not learned from data (a plant's compiled model, a task's
loaded waypoints, a face's mesh).

A class mixes :class:`BuiltOnFirstUse` in and moves its checks and set-up into ``_build()``.
Construction then costs nothing and cannot fail; ``clone``, ``get_params`` and ``repr`` see
exactly the constructor's arguments. The first read of anything ``_build()`` derives (``muscles``,
``mj_model``, ``waypoints`` …) builds, as does :meth:`check_params`, which plan-time
pre-validation calls to raise a bad value's error before any stage runs (Hydra's compose-time
check, then scikit-learn's first-use check). ``set_params`` drops what was built, so the next
use builds from the new parameters — nothing stale survives a change.

A method that writes run state without first reading anything derived (``set_state`` storing the
given state) must call ``self.check_params()`` first: otherwise the build a later read triggers
would overwrite that state (``tests/swap/test_conformance.py`` checks every plant option).
"""
from __future__ import annotations

from typing import Any

_BUILT = "_built_"     # False while building, True once built


class BuiltOnFirstUse:
    """Mixin: ``_build()`` runs once, on first use of a derived attribute or on ``check_params()``."""

    def _build(self) -> None:   # pragma: no cover - every user overrides it
        raise NotImplementedError

    def check_params(self):
        """Validate the parameters and build (once); returns self. Raises the component's own
        error naming the parameter at fault."""
        d = self.__dict__
        if _BUILT not in d:
            before = set(d)
            d[_BUILT] = False           # building: a missing attribute is a plain AttributeError
            try:
                self._build()
            except BaseException:
                for k in set(d) - before:
                    del d[k]
                raise
            d[_BUILT] = True
        return self

    def __getattr__(self, name: str) -> Any:
        # only reached when normal lookup fails: an attribute _build() derives, not built yet
        d = self.__dict__
        if name.startswith(("__", "_repr_", "_ipython_")) or _BUILT in d or name == _BUILT:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        self.check_params()
        return object.__getattribute__(self, name)

    def set_params(self, **params):
        """scikit-learn's ``set_params``; what was built from the old values is dropped."""
        out = super().set_params(**params)   # type: ignore[misc]
        self._unbuild()
        return out

    def _unbuild(self) -> None:
        """Forget everything but the constructor's parameters (built state, caches, run state)."""
        keep = set(self._get_param_names())   # type: ignore[attr-defined]  (BaseEstimator's)
        for k in [k for k in self.__dict__ if k not in keep]:
            del self.__dict__[k]

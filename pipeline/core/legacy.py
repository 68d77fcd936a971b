"""Motorlab 0.1's import names, still accepted in configs with a warning naming the new one."""
from __future__ import annotations

from typing import Any

#: Top-level import names Motorlab 0.1 installed; since 0.2 they live under ``motorlab.``.
LEGACY_TOPS = ("pipeline", "stages", "plants", "learners", "controllers", "tasks")
_warned: set[str] = set()


def modern_name(dotted: str) -> str:
    """``plants.finger.Finger`` → ``motorlab.plants.finger.Finger`` (with a ``FutureWarning``
    naming the new spelling, once per name); any other name unchanged. The old spellings keep
    working through Motorlab 0.2 and go in 0.3."""
    top, dot, _ = dotted.partition(".")
    if not dot or top not in LEGACY_TOPS or _is_users(top):
        return dotted
    new = "motorlab." + dotted
    if dotted not in _warned:
        import warnings

        _warned.add(dotted)
        warnings.warn(f"{dotted!r} is Motorlab 0.1's name; write {new!r} (the old spelling stops "
                      "working in Motorlab 0.3)", FutureWarning, stacklevel=2)
    return new


def upgrade_names(v: Any) -> Any:
    """The config with every ``_target_`` and stage ``run`` in Motorlab 0.1's spelling rewritten
    (:func:`modern_name`), so that keys, checks and imports see one spelling."""
    if isinstance(v, dict):
        out = {}
        for k, x in v.items():
            if k in ("_target_", "run") and isinstance(x, str):
                out[k] = modern_name(x)
            else:
                out[k] = upgrade_names(x)
        return out
    if isinstance(v, list):
        return [upgrade_names(x) for x in v]
    return v


def _is_users(top: str) -> bool:
    """A top-level module of that name exists and is not one of Motorlab's folders (a lab's own
    ``tasks`` package, say): its names are the user's, not Motorlab 0.1's."""
    import importlib.util
    from pathlib import Path

    from motorlab import package_root

    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return False
    if spec is None:
        return False
    where = list(spec.submodule_search_locations or []) or [spec.origin or ""]
    ours = package_root().resolve()
    return not any(Path(w).resolve().parent == ours for w in where if w)

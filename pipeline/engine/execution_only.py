"""Execution-only parameters: settings that change how fast a stage runs, never what
it returns — left out of cache keys, so changing them reruns nothing.

A component declares its own in a class attribute ``execution_only`` (a tuple of ``__init__``
parameter names; :class:`motorlab.plants.mjcf.MjcfPlant` declares ``n_threads``: each row is
settled alone, so any thread count gives the same bits). scikit-learn's ``verbose`` is
execution-only; its ``n_jobs`` is NOT: a random forest's prediction sums its trees in a
thread-dependent order, so ``n_jobs=1`` and ``2`` differ in the last bit (measured,
tests/engine/test_execution_only.py), and a key must not hide that. The root settings that only
choose how a run executes (``executor``, ``logger``, ``MOTORLAB_PROGRESS``, ``store``) never
reach a stage's parameters, and a sharded stage's key does not depend on its chunk size (only
its chunks' keys do)."""
from __future__ import annotations

import importlib
from functools import lru_cache
from typing import Any

from motorlab.pipeline.core.memo import Memo
from motorlab.pipeline.engine.fingerprint import code_stamp

#: execution-only parameters of third-party targets, by module prefix
THIRD_PARTY: dict[str, tuple[str, ...]] = {"sklearn.": ("verbose",)}


_DECLARED = Memo("execution-only")   # {target: [code stamp, declared names]} across processes


@lru_cache(maxsize=256)
def execution_only(target: str) -> frozenset[str]:
    """The execution-only parameter names of a ``_target_`` (empty when it cannot be imported:
    then everything stays in the key). What a class declares is memoised per user while its
    code is unchanged (pipeline/core/memo.py), so a cached run need not import it."""
    stamp = code_stamp(target)
    hit = _DECLARED.get(target, stamp)
    if isinstance(hit, list):
        return frozenset(str(n) for n in hit)
    names, imported = _execution_only(target)
    if imported:   # a target that cannot be imported is asked again next time
        _DECLARED.put(target, stamp, sorted(names))
    return frozenset(names)


def _execution_only(target: str) -> tuple[set[str], bool]:
    names: set[str] = set()
    for prefix, params in THIRD_PARTY.items():
        if target.startswith(prefix):
            names.update(params)
    mod, _, attr = target.rpartition(".")
    try:
        obj = getattr(importlib.import_module(mod), attr)
    except Exception:
        return names, False
    declared = getattr(obj, "execution_only", ())
    if isinstance(declared, (tuple, list, frozenset, set)):
        names.update(str(n) for n in declared)
    return names, True


def keyed(v: Any) -> Any:
    """A stage's parameters without the execution-only parameters of any ``_target_`` in them."""
    if isinstance(v, dict):
        drop = execution_only(v["_target_"]) if isinstance(v.get("_target_"), str) else frozenset()
        return {k: keyed(x) for k, x in v.items() if k not in drop}
    if isinstance(v, list):
        return [keyed(x) for x in v]
    return v

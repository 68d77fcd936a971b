"""Validation of a composed config before anything runs (promise 7 of RELIABILITY.md).

* Root keys: only the known ones (``+typo=1`` is rejected, naming ``typo``).
* Types and ranges of root values (``seed=abc`` is rejected, naming ``seed``).
* Every subtree with a ``_target_``: its keys must be parameters of the target, and values must
  satisfy the target's ``_parameter_constraints`` (scikit-learn's own constraint system for
  estimators, a small ``(type, lo, hi)`` table for Motorlab's classes).
* The stage graph itself (unknown stage, cycle, unknown function).
"""
from __future__ import annotations

import importlib
from pathlib import Path
import inspect
import math
from typing import Any

ROOT_KEYS = {
    "name": "experiment name (str); names report/<name>.csv",
    "seed": "root seed (int >= 0)",
    "cache_salt": "string mixed into every key",
    "store": "store path (str) or null for $MOTORLAB_STORE / artifacts/",
    "outputs": "list of stage names to produce (null: the pipeline's report stage)",
    "plant": "config group", "design": "config group", "learner": "config group",
    "controller": "config group", "task": "config group", "scale": "config group",
    "pipeline": "config group", "experiment": "config group", "thesis": "thesis reference values",
    "executor": "config group (simulate chunk executor)", "hydra": "Hydra's own settings",
    "params": "experiment parameters (mapping)", "report": "report options (mapping)",
    "logger": "config group (logger=mlflow: MLflow tracking; null: none)",  # issue 16
}


class ConfigError(ValueError):
    """A config value is unknown, of the wrong type, or out of range."""


def _check_root(cfg: dict[str, Any]) -> None:
    unknown = [k for k in cfg if k not in ROOT_KEYS]
    if unknown:
        raise ConfigError(f"unknown config key {unknown[0]!r} (allowed top-level keys: "
                          f"{', '.join(sorted(k for k in ROOT_KEYS if k != 'hydra'))})")
    seed = cfg.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed: expected a non-negative integer, got {seed!r}")
    if not isinstance(cfg.get("cache_salt", ""), str):
        raise ConfigError(f"cache_salt: expected a string, got {cfg.get('cache_salt')!r}")
    st = cfg.get("store")
    if st is not None and not isinstance(st, str):
        raise ConfigError(f"store: expected a path string or null, got {st!r}")
    outs = cfg.get("outputs")
    if outs is not None and not (isinstance(outs, list) and all(isinstance(o, str) for o in outs)):
        raise ConfigError(f"outputs: expected a list of stage names, got {outs!r}")
    scale = cfg.get("scale") or {}
    if not isinstance(scale, dict):
        raise ConfigError("scale: expected a mapping of sample counts")
    for k, v in scale.items():
        if k == "name":
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ConfigError(f"scale.{k}: expected a positive number, got {v!r}")


def _import_target(path: str, where: str):
    mod, _, attr = path.rpartition(".")
    try:
        obj = getattr(importlib.import_module(mod), attr)
    except (ImportError, AttributeError, ValueError):
        raise ConfigError(f"{where}._target_: cannot import {path!r}") from None
    return obj


def _check_simple(where: str, name: str, value: Any, spec: tuple) -> None:
    kind, lo, hi = (spec + (None, None))[:3]
    optional = kind.endswith("?")
    kind = kind.rstrip("?")
    if value is None:
        if optional:
            return
        raise ConfigError(f"{where}.{name}: must not be null")
    if kind in ("int", "float"):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if kind == "int":
            ok = ok and float(value).is_integer()
        if not ok or (isinstance(value, float) and not math.isfinite(value)):
            raise ConfigError(f"{where}.{name}: expected {'an integer' if kind == 'int' else 'a finite number'}"
                              f" in [{lo}, {hi}], got {value!r}")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise ConfigError(f"{where}.{name}: {value!r} is out of range [{lo}, {hi}]")
    elif kind == "choice":
        if value not in lo:
            raise ConfigError(f"{where}.{name}: {value!r} is not one of {list(lo)}")
    elif kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{where}.{name}: expected a string, got {value!r}")
    elif kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{where}.{name}: expected true/false, got {value!r}")


def check_target(where: str, node: dict[str, Any]) -> None:
    target = node["_target_"]
    obj = _import_target(target, where)
    params = {k: v for k, v in node.items() if not k.startswith("_")}
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        sig = None
    if sig is not None and not any(p.kind == p.VAR_KEYWORD for p in sig.parameters.values()):
        allowed = [n for n, p in sig.parameters.items() if p.kind not in (p.VAR_POSITIONAL,)]
        for k in params:
            if k not in sig.parameters:
                raise ConfigError(f"{where}.{k}: unknown parameter of {target} (allowed: {', '.join(allowed)})")
    from pipeline.fingerprint import MODEL_SUFFIXES, model_file_candidates, resolve_model_file

    for k, v in params.items():   # a model file that does not exist is a config error, not a crash mid-run
        if isinstance(v, str) and Path(v).suffix.lower() in MODEL_SUFFIXES and "://" not in v:
            if resolve_model_file(v) is None:
                looked = ", ".join(map(str, model_file_candidates(v)))
                raise ConfigError(f"{where}.{k}: file {v!r} not found (looked at {looked})")
    constraints = getattr(obj, "_parameter_constraints", None)
    if not isinstance(constraints, dict):
        return
    simple = {k: v for k, v in constraints.items() if isinstance(v, tuple)}
    for k, spec in simple.items():
        if k in params:
            _check_simple(where, k, params[k], spec)
    if len(simple) < len(constraints):  # scikit-learn's constraint system
        try:
            from sklearn.utils._param_validation import InvalidParameterError, validate_parameter_constraints
        except ImportError:
            return
        sk = {k: v for k, v in constraints.items() if not isinstance(v, tuple)}
        vals = {k: _tuplify(v) for k, v in params.items() if k in sk}
        try:
            validate_parameter_constraints(sk, vals, caller_name=target)
        except InvalidParameterError as e:
            raise ConfigError(f"{where}: {e}") from None


def _tuplify(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


def _walk_targets(v: Any, where: str, found: list[tuple[str, dict]]) -> None:
    if isinstance(v, dict):
        if isinstance(v.get("_target_"), str):
            found.append((where, v))
        for k, x in v.items():
            if not str(k).startswith("_"):
                _walk_targets(x, f"{where}.{k}", found)
    elif isinstance(v, list):
        for i, x in enumerate(v):
            _walk_targets(x, f"{where}[{i}]", found)


def _stamp(where: str, node: dict[str, Any]) -> str:
    """Digest of a target config + the code it names: a passed check need not be repeated."""
    from pipeline import canonical
    from pipeline.fingerprint import code_fingerprint, library_versions

    mod = node["_target_"].rpartition(".")[0]
    return canonical.digest({"where": where, "node": node, "code": code_fingerprint([mod]),
                             "libs": library_versions(), "v": 1})


def validate(cfg: dict[str, Any], stamps: "Path | None" = None) -> list[str]:
    """Raise ConfigError naming the first bad key. ``cfg`` is the resolved container without hydra.

    Target checks import the target's module; a check that passed before for the same config and
    code is skipped when ``stamps`` (a directory) holds its digest. Returns the digests checked now.
    """
    _check_root(cfg)
    found: list[tuple[str, dict]] = []
    for group in ("plant", "learner", "controller", "task", "design", "executor", "params"):
        if cfg.get(group) is not None:
            _walk_targets(cfg[group], group, found)
    new = []
    for where, node in found:
        d = _stamp(where, node)
        if stamps is not None and (stamps / d).exists():
            continue
        check_target(where, node)
        new.append(d)
    return new

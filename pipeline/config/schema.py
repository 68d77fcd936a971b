"""Validation of a composed config before anything runs (promise 7 of RELIABILITY.md).

* Root keys: only the known ones (``+typo=1`` is rejected, naming ``typo``).
* Types and ranges of root values (``seed=abc`` is rejected, naming ``seed``).
* Every subtree with a ``_target_``: its keys must be parameters of the target, and values must
  satisfy the target's ``_parameter_constraints`` (scikit-learn's own constraint system for
  estimators, a small ``(type, lo, hi)`` table for Motorlab's classes).
* The stage graph itself (unknown stage, cycle, unknown function).
* Every check that needs no simulation runs here, at plan time: plants are checked by their
  class's ``check_config`` (an MJCF is parsed and compiled by content, its site and actuators
  looked up), tasks are built (a waypoint CSV is read and checked line by line).
* Derived values, never typed by hand: ``${motorlab_actuators:${plant}}`` (a resolver) is the
  plant's actuator count (the design's dimension), and each plant subtree gets ``_files_`` =
  the plant's own ``model_files()`` (what the cache keys hash), see :func:`derive`.
* :func:`check_overrides`: a group or ``params.*`` override the selected pipeline never reads
  is an error naming it and the experiments that do read it.
"""
from __future__ import annotations

import inspect
import math
import re
from functools import lru_cache
from pathlib import Path
from typing import Any, cast

from motorlab.pipeline.config.components import (  # noqa: F401 (re-exported)
    _check_key,
    _import_target,
    _named,
    _one_line,
    _plant_info,
    _plant_info_checked,
    _plant_instance,
    _resolve_actuators,
    built_memo_key,
    class_facts,
    is_plant,
    passed_before,
    plant_actuators,
    remember_pass,
    strip_meta,
)
from motorlab.pipeline.config.hints import did_you_mean, nearest
from motorlab.pipeline.config.precheck import check_finite, check_stage_args
from motorlab.pipeline.core.errors import ConfigError  # noqa: F401 (re-exported)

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
    "objective": "table metric a job returns to the sweeper as a float (str) or null",
    "logger": "config group (logger=mlflow: MLflow tracking; null: none)",
    "diagnostics": "workspace diagnostics (mapping: strict, max_at_limit, min_settled)",
    "remote": "remote store: name/url, pull/push as a run-cache (mapping)",
    "muscles": "config group (the finger muscle model; the finger plants merge it)",
}



def _check_root(cfg: dict[str, Any]) -> None:
    unknown = [k for k in cfg if k not in ROOT_KEYS]
    if unknown:
        allowed = sorted(k for k in ROOT_KEYS if k != 'hydra')
        raise ConfigError(f"unknown config key {unknown[0]!r} (allowed top-level keys: "
                          f"{', '.join(allowed)}){did_you_mean(unknown[0], allowed)}")
    seed = cfg.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed: expected a non-negative integer, got {seed!r}")
    if not isinstance(cfg.get("cache_salt", ""), str):
        raise ConfigError(f"cache_salt: expected a string, got {cfg.get('cache_salt')!r}")
    # -- `name` becomes file names (report/<name>.csv, the sweep table) --------
    if cfg.get("name") is not None:
        from motorlab.pipeline.core.safepath import UnsafePath, check_name

        try:
            check_name(str(cfg["name"]), "name")
        except UnsafePath as e:
            raise ConfigError(str(e)) from None
    st = cfg.get("store")
    if st is not None and not isinstance(st, str):
        raise ConfigError(f"store: expected a path string or null, got {st!r}")
    obj = cfg.get("objective")
    if obj is not None and not (isinstance(obj, str) and obj):
        raise ConfigError(f"objective: expected the name of a table metric (e.g. error_cm) or null, got {obj!r}")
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
            raise ConfigError(f"scale.{k}: expected a positive integer (a sample count), got {v!r}")
        if isinstance(v, float):   # the stages take ints (1e3 is the float 1000.0)
            raise ConfigError(f"scale.{k}: expected a positive integer (a sample count), got {v!r}"
                              + (f" (write {int(v)})" if v.is_integer() else ""))
    _check_executor(cfg.get("executor"))


#: executor kinds and their keys (pipeline/engine/executors.py reads these).
EXECUTOR_KEYS = {"local": {"kind", "workers", "stages"}, "ray": {"kind", "address", "num_cpus"}}


def _check_executor(ex: Any) -> None:
    if ex is None:
        return
    if not isinstance(ex, dict):
        raise ConfigError(f"executor: expected a mapping (executor=local or executor=ray), got {ex!r}")
    kind = ex.get("kind")
    if kind not in EXECUTOR_KEYS:
        raise ConfigError(f"executor.kind: {kind!r} is not one of {sorted(EXECUTOR_KEYS)}")
    unknown = sorted(set(ex) - EXECUTOR_KEYS[kind])
    if unknown:
        raise ConfigError(f"executor.{unknown[0]}: unknown key for executor kind {kind!r} "
                          f"(allowed: {', '.join(sorted(EXECUTOR_KEYS[kind]))})")
    for k in ("workers", "num_cpus"):
        v = ex.get(k)
        if k in ex and not (k == "num_cpus" and v is None) and (
                isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise ConfigError(f"executor.{k}: expected a positive integer, got {v!r}")
    addr = ex.get("address")
    if addr is not None and not isinstance(addr, str):
        raise ConfigError(f"executor.address: expected a string (auto, ray://host:port) or null, got {addr!r}")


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
    from motorlab.pipeline.engine.fingerprint import MODEL_SUFFIXES, model_file_candidates, resolve_model_file

    for k, v in params.items():   # a model file that does not exist is a config error, not a crash mid-run
        if isinstance(v, str) and Path(v).suffix.lower() in MODEL_SUFFIXES and "://" not in v:
            if resolve_model_file(v) is None:
                looked = ", ".join(map(str, model_file_candidates(v)))
                kind = "is a directory, not a file" if any(c.is_dir() for c in model_file_candidates(v)) \
                    else "not found"
                raise ConfigError(f"{where}.{k}: file {v!r} {kind} (looked at {looked})")
    constraints = getattr(obj, "_parameter_constraints", None)
    if not isinstance(constraints, dict):
        return
    # one checker for every component kind: scikit-learn's constraint system, the code the
    # components' own BaseEstimator._validate_params runs
    from motorlab._sklearn import InvalidParameterError, validate_parameter_constraints

    for k in constraints:
        if k in params and not (isinstance(params[k], dict) and "_target_" in params[k]):
            # (a nested component, e.g. MultiOutputRegressor's estimator, is checked as its own
            # target; here it is still a config, not an object with fit/predict)
            try:
                validate_parameter_constraints({k: constraints[k]}, {k: _tuplify(params[k], constraints[k])},
                                               caller_name=target)
            except InvalidParameterError as e:
                raise ConfigError(f"{where}.{k}: {e}") from None


def _tuplify(v: Any, constraint: Any) -> Any:
    """Config lists arrive as lists; a constraint that allows tuples but not lists gets a tuple."""
    if isinstance(v, list) and tuple in constraint and list not in constraint and "array-like" not in constraint:
        return tuple(v)
    return v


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
    from motorlab.pipeline.core import canonical
    from motorlab.pipeline.engine.fingerprint import code_fingerprint, library_versions

    mod = node["_target_"].rpartition(".")[0]
    return canonical.digest({"where": where, "node": node, "code": code_fingerprint([mod]),
                             "libs": library_versions(), "v": 1})


def validate(cfg: dict[str, Any], stamps: "Path | None" = None) -> list[str]:
    """Raise ConfigError naming the first bad key. ``cfg`` is the resolved container without hydra.

    Target checks import the target's module; a check that passed before for the same config and
    code is skipped when ``stamps`` (a directory) holds its digest. Returns the digests checked now.
    """
    check_finite(cfg)        # NaN / inf anywhere is one line naming the key
    _check_root(cfg)
    found: list[tuple[str, dict]] = []
    for group in ("plant", "learner", "controller", "task", "design", "executor", "params"):
        if cfg.get(group) is not None:
            _walk_targets(cfg[group], group, found)
    new = []
    for where, node in found:
        d = _stamp(where, node)
        if stamps is None or not (stamps / d).exists():
            check_target(where, node)
            new.append(d)
        # checks that read files (an MJCF, a waypoint CSV) run every time: the stamp digests
        # the config and code, not the files' content
        if is_plant(node):
            plant_actuators(where, node)
        _check_built(where, node)
    _check_diagnostics(cfg)
    _check_design_range(cfg)
    check_stage_args(cfg)     # stage argument types, the control step vs the model timestep
    derive(cfg)
    return new


# -- the diagnostics block and the design range against the plant -----------------------
_DIAGNOSTICS = {"strict": "true or false", "max_at_limit": "a number in [0, 1]",
                "min_settled": "a number in [0, 1]"}


def _check_diagnostics(cfg: dict[str, Any]) -> None:
    d = cfg.get("diagnostics")
    if d is None:
        return
    if not isinstance(d, dict):
        raise ConfigError(f"diagnostics: expected a mapping ({', '.join(_DIAGNOSTICS)}), got {d!r}")
    for k, v in d.items():
        if k not in _DIAGNOSTICS:
            raise ConfigError(f"diagnostics.{k}: unknown key (allowed: {', '.join(_DIAGNOSTICS)})")
        ok = isinstance(v, bool) if k == "strict" else (
            isinstance(v, (int, float)) and not isinstance(v, bool) and 0.0 <= float(v) <= 1.0)
        if not ok:
            raise ConfigError(f"diagnostics.{k}: {v!r} is not allowed; allowed: {_DIAGNOSTICS[k]}")


def _check_design_range(cfg: dict[str, Any]) -> None:
    """``design.low`` / ``design.high`` (and the plant's ``design_low`` / ``design_high``) against
    the plant, at plan time: one number or one per actuator, ``ctrl_low <= low < high <=
    ctrl_high``; ``high: auto`` needs a plant that reports joint limits."""
    import json

    design, plant = cfg.get("design"), cfg.get("plant")
    if not (isinstance(design, dict) and isinstance(plant, dict) and isinstance(plant.get("_target_"), str)):
        return
    stages = (cfg.get("pipeline") or {}).get("stages") if isinstance(cfg.get("pipeline"), dict) else None
    if not isinstance(stages, dict) or not any(isinstance(st, dict) and st.get("run") == "motorlab.stages.design.ranges"
                                               for st in stages.values()):
        return   # no design_range stage reads the range here (a composite's parts are checked one by one)
    low, high = design.get("low"), design.get("high")
    keys = ["design.low", "design.high"]
    if low is None and plant.get("design_low") is not None:
        low, keys[0] = plant["design_low"], "plant.design_low"
    if high is None and plant.get("design_high") is not None:
        high, keys[1] = plant["design_high"], "plant.design_high"
    if low is None and high is None:
        return   # the ctrlrange: nothing to check (and no plant to build)
    params = {k: v for k, v in strip_meta(plant).items() if k != "_target_"}
    try:
        built = _plant_instance(plant["_target_"], json.dumps(params, sort_keys=True, default=str))
    except Exception as e:
        raise _named("plant", e, params) from None
    check = getattr(built, "check_design_range", None)
    if check is None:
        return   # a plant without the check: the design_range stage checks at run time
    try:
        check(low, high, keys=tuple(keys), name=plant["_target_"])
    except ValueError as e:
        raise ConfigError(_one_line(e)) from None


# -- plan-time checks that need the component itself (no simulation) ---------------------------
def _check_built(where: str, node: dict[str, Any]) -> None:
    """Components that check their inputs once built (``_check_at_plan_``): build it (a task
    reading a waypoint CSV checks in its constructor) and call its ``check_params()`` if it has
    one (a controller's rules between parameters, e.g. alpha + beta + gamma = 1)."""
    if not class_facts(node["_target_"], where)["check_at_plan"]:
        return
    key, stamp = built_memo_key(where, node)
    if passed_before(key, stamp):   # same config, code and files: it built before
        return
    from hydra.utils import instantiate

    params = {k: v for k, v in strip_meta(node).items() if k != "_target_"}
    try:
        built = instantiate(strip_meta(node), _convert_="all")
        check = getattr(built, "check_params", None)
        if callable(check):
            check()
    except Exception as e:
        raise _named(where, e, params) from None
    remember_pass(key, stamp, node)


def derive(cfg: dict[str, Any]) -> None:
    """Fill each plant subtree's ``_files_`` with the plant's ``model_files()`` (in place, also
    inside the pipeline's stage configs): the model files cache keys hash come from the plant,
    not from a hand-kept list. Paths inside the checkout are made relative by the keys."""
    def walk(v: Any, where: str) -> None:
        if isinstance(v, dict):
            if isinstance(v.get("_target_"), str) and is_plant(v):
                v["_files_"] = list(_plant_info_checked(where, v)[1])
            for k, x in v.items():
                if not str(k).startswith("_"):
                    walk(x, f"{where}.{k}" if where else str(k))
        elif isinstance(v, list):
            for i, x in enumerate(v):
                walk(x, f"{where}[{i}]")

    walk(cfg, "")


# -- overrides the selected pipeline does not read -----------------------------------------------
#: Root keys whose overrides must be read by a stage of the selected pipeline (``executor`` is
#: read by the engine, the others are the run's own settings).
CHECKED_ROOTS = ("plant", "design", "learner", "controller", "task", "scale", "params", "muscles")

_INTERP = re.compile(r"\$\{([A-Za-z_][\w.]*)\}")
_SELECT = re.compile(r"oc\.select:\s*([A-Za-z_][\w.]*)")


def _strings(v: Any) -> list[str]:
    if isinstance(v, dict):
        return [s for x in v.values() for s in _strings(x)]
    if isinstance(v, list):
        return [s for x in v for s in _strings(x)]
    return [v] if isinstance(v, str) else []


def _subtree(raw: dict[str, Any], path: str) -> Any:
    node: Any = raw
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def pipeline_reads(raw: dict[str, Any], choices: dict[str, Any] | None = None) -> set[str]:
    """The config paths the stages of ``raw``'s pipeline read (unresolved config): every
    interpolation in the stage graph, then, transitively, every interpolation in what those
    name (``task.plane: ${oc.select:params.plane,…}`` makes ``params.plane`` read). With Hydra's
    group ``choices``, also the groups merged into a node that is read (:func:`_merged_groups`)."""
    todo = [s for s in _strings(raw.get("pipeline")) if "${" in s]
    reads: set[str] = set()
    while todo:
        s = todo.pop()
        for path in _INTERP.findall(s) + _SELECT.findall(s):
            if path in reads:
                continue
            reads.add(path)
            todo.extend(x for x in _strings(_subtree(raw, path)) if "${" in x)
    return reads | _merged_groups(choices or {}, reads)


def _merged_groups(choices: dict[str, Any], reads: set[str]) -> set[str]:
    """Groups whose chosen option is also merged into a node the stages read: Hydra's choice
    ``G@P`` (P read) equal to ``G``'s own — the finger plants pull the ``muscles`` choice into
    their node (``- /muscles@_here_: ${muscles}``, choice ``muscles@plant``)."""
    out = set()
    for key, choice in choices.items():
        group, at, package = str(key).partition("@")
        if at and choice is not None and choice == choices.get(group) and _is_read(package, reads):
            out.add(group)
    return out


def _follows(group: str, overrides: list[str], choices: dict[str, Any], reads: set[str]) -> bool:
    """Whether the merged entries of ``group`` follow its choice (rather than naming the same
    option by chance): under another option of the group they change with it."""
    from motorlab.pipeline.config.compose import group_options

    other = next((o for o in group_options(group) if o != choices.get(group)), None)
    if other is None:
        return True
    _, moved = _raw(list(overrides) + [f"{group}={other}"])
    return any(str(k).startswith(group + "@") and v == choices.get(group) and moved.get(k) == other
               and _is_read(str(k).partition("@")[2], reads) for k, v in choices.items())


def _is_read(key: str, reads: set[str]) -> bool:
    return any(key == r or key.startswith(r + ".") or r.startswith(key + ".") for r in reads)


def _raw(overrides: list[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The unresolved config of ``overrides`` and Hydra's group choices (``{"plant": "finger",
    "muscles@plant": "thesis", …}``)."""
    from omegaconf import OmegaConf

    from motorlab.pipeline.config.compose import compose, job_config

    cfg = compose(overrides, with_hydra=True)
    choices = OmegaConf.to_container(cfg.hydra.runtime.choices)
    raw = OmegaConf.to_container(job_config(cfg, resolve=False), resolve=False)
    assert isinstance(raw, dict) and isinstance(choices, dict)
    return cast(dict[str, Any], raw), cast(dict[str, Any], choices)


@lru_cache(maxsize=None)
def _experiment_reads(path: str, mtime: float) -> frozenset[str] | None:
    try:
        raw, choices = _raw([f"experiment={Path(path).stem}"])
    except Exception:
        return None
    if (raw.get("pipeline") or {}).get("parts"):
        return None
    return frozenset(pipeline_reads(raw, choices))


def experiments_reading(key: str) -> list[str]:
    """The experiments (``conf/experiment/*.yaml``) whose pipeline reads ``key``."""
    from motorlab.pipeline.core.paths import conf_dir

    out = []
    for f in sorted((conf_dir() / "experiment").glob("*.yaml")):
        reads = _experiment_reads(str(f), f.stat().st_mtime)
        if reads is not None and _is_read(key, set(reads)):
            out.append(f.stem)
    return out


def check_overrides(plain: dict[str, Any], overrides: list[str] | None) -> None:
    """A group override (``controller=passive``) or a ``plant.*``/``params.*``/… key that no
    stage of the selected pipeline reads is an error, before anything runs: one line naming the
    key and the experiments that do read it. Composite pipelines (``parts``) are checked part
    by part elsewhere; overrides of ``hydra``, ``experiment``, root settings pass."""
    pipe = plain.get("pipeline")
    if not overrides or not isinstance(pipe, dict) or pipe.get("parts"):
        return
    keys = []
    for o in overrides:
        k = o.split("=", 1)[0].lstrip("+~")
        if "@" in k or k.split(".")[0] not in CHECKED_ROOTS:
            continue
        keys.append(k)
    if not keys:
        return
    raw, choices = _raw(list(overrides))
    reads = pipeline_reads(raw)
    merged = _merged_groups(choices, reads)
    for k in keys:
        if _is_read(k, reads) or (k in merged and _follows(k, overrides, choices, reads)):
            continue
        users = experiments_reading(k)
        name = plain.get("name") or "?"
        group = k.split(".")[0]
        hint = (f"experiments whose pipeline reads it: {', '.join(users)}" if users
                else "no experiment reads it")
        what = "the config group" if "." not in k else "the key"
        hint += _nearest_sibling(plain, k)
        raise ConfigError(f"{k}: {what} {k!r} is not read by any stage of pipeline "
                          f"{pipe.get('name', '?')!r} (experiment {name!r}), so overriding it "
                          f"would change nothing; {hint}"
                          + (" (the tracking tables read params.controllers.<label>)"
                             if group == "controller" and "params.controllers" in " ".join(sorted(reads)) else ""))


def _nearest_sibling(plain: dict[str, Any], key: str) -> str:
    """``"; did you mean 'scale.n_train'?"`` when ``key`` (added with ``+``) is a near miss of a
    key its node already has, else ``""``."""
    head, _, leaf = key.rpartition(".")
    node: Any = plain
    for part in head.split(".") if head else []:
        node = node.get(part) if isinstance(node, dict) else None
    if not head or not isinstance(node, dict):   # a group override (muscles=…) is no near miss
        return ""
    others = [str(k) for k in node if str(k) != leaf]
    m = nearest(leaf, others)
    return f"; did you mean {(head + '.' if head else '') + m!r}?" if m else ""

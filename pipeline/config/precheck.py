"""Plan-time checks of what a stage would reject, run by ``schema.validate`` before
any run directory exists:

* a number that is NaN or ±inf anywhere in the config (a config is keyed by canonical JSON,
  which has no NaN): one line naming the key;
* each stage argument against its function's annotation, read from the source (no import):
  an ``int`` argument given a float (``scale.n_train=1e3`` is ``1000.0``) or a ``float``
  argument given a non-number is refused as the stage's own code would refuse it;
* an argument a stage module names in its ``PLAN_CHECKS`` (a literal ``{argument: "module.function"}``
  at the module's top level, read from the source): that light function is imported and called
  with the argument's value; its ValueError / TypeError is one line naming the stage and argument
  (e.g. the tracking stages' trial spec, ``params.ch5.trial``);
* the control step: a stage given a plant and a ``dt`` (identification, tracking) and the task's
  ``dt``, checked against the model's timestep by the plant's own ``check_control_step`` (the
  function the controllers call, :func:`motorlab.plants.base.check_control_step`).
"""
from __future__ import annotations

import json
import math
from functools import lru_cache
from typing import Any

from motorlab.pipeline.config.components import (
    _named,
    _plant_info_checked,
    _plant_instance,
    built_memo_key,
    passed_before,
    remember_pass,
    strip_meta,
)
from motorlab.pipeline.core.errors import ConfigError

_INT = {"int", "int | None", "Optional[int]"}
_FLOAT = {"float", "float | None", "Optional[float]"}


def check_finite(v: Any, where: str = "") -> None:
    """ConfigError naming the first NaN / ±inf number in ``v`` (``hydra`` is skipped)."""
    if isinstance(v, float) and not math.isfinite(v):
        raise ConfigError(f"{where or 'config'}: {v!r} is not allowed (a finite number)")
    if isinstance(v, dict):
        for k, x in v.items():
            if not (where == "" and k == "hydra"):
                check_finite(x, f"{where}.{k}" if where else str(k))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            check_finite(x, f"{where}[{i}]")


@lru_cache(maxsize=256)
def _facts_of(path: str) -> dict[str, Any]:
    """A first-party stage function's facts (``module.function``) read from its source
    (:func:`~motorlab.pipeline.engine.fingerprint.function_facts`); {} when it cannot be read
    (then the stage checks at run time)."""
    from motorlab.pipeline.engine.fingerprint import function_facts
    from motorlab.pipeline.engine.locate import source_file

    mod_name, _, fn_name = path.rpartition(".")
    try:
        f = source_file(mod_name) if mod_name else None
        facts = function_facts(f, fn_name) if f is not None else None
    except (OSError, SyntaxError, ValueError, UnicodeDecodeError):
        return {}
    return facts or {}


def annotations_of(path: str) -> dict[str, str]:
    """{argument: annotation source} of a stage function (``module.function``)."""
    return dict(_facts_of(path).get("annotations", {}))


def plan_checks_of(path: str) -> dict[str, str]:
    """{argument: "module.function"}: the ``PLAN_CHECKS`` literal of a stage function's module."""
    return dict(_facts_of(path).get("plan_checks", {}))


def _run_plan_check(stage: str, k: str, fn_path: str, v: Any) -> None:
    import importlib

    mod_name, _, fn_name = fn_path.rpartition(".")
    try:
        fn = getattr(importlib.import_module(mod_name), fn_name)
    except (ImportError, AttributeError):
        return   # the stage's own code checks at run time
    try:
        fn(v)
    except (ValueError, TypeError) as e:
        raise ConfigError(f"stage {stage!r} argument {k!r}: {e}") from None


def _merged_with(spec: Any) -> dict[str, Any]:
    """A stage's ``with`` as the graph merges it (:func:`motorlab.pipeline.engine.graph.merge_with`);
    a malformed one is left to the graph's own error."""
    from motorlab.pipeline.engine.graph import GraphError, merge_with

    try:
        return merge_with(spec, "")
    except GraphError:
        return {}


def _check_arg(stage: str, k: str, ann: str | None, v: Any) -> None:
    where = f"stage {stage!r} argument {k!r}"
    if ann in _INT and v is not None and (isinstance(v, bool) or not isinstance(v, int)):
        hint = f" (write {int(v)})" if isinstance(v, float) and v.is_integer() else ""
        raise ConfigError(f"{where}: expected an integer, got {v!r}{hint}")
    if ann in _FLOAT and v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
        raise ConfigError(f"{where}: expected a number, got {v!r}")


def _stages(cfg: dict[str, Any]) -> dict[str, Any]:
    pipe = cfg.get("pipeline")
    st = pipe.get("stages") if isinstance(pipe, dict) else None
    return st if isinstance(st, dict) else {}


def check_stage_args(cfg: dict[str, Any]) -> None:
    """Every stage's arguments against its function's ``int`` / ``float`` annotations and its
    module's ``PLAN_CHECKS``, and every (plant, dt) pair against the model's timestep."""
    for name, st in _stages(cfg).items():
        if not isinstance(st, dict) or not isinstance(st.get("run"), str):
            continue
        params = _merged_with(st.get("with"))
        ann = annotations_of(st["run"])
        for k, v in params.items():
            _check_arg(str(name), str(k), ann.get(k), v)
        for k, fn_path in plan_checks_of(st["run"]).items():
            if k in params:
                _run_plan_check(str(name), k, fn_path, params[k])
        if isinstance(params.get("plant"), dict) and isinstance(params.get("dt"), (int, float)):
            _check_step(params["plant"], params["dt"], f"stage {name!r}: the control step (params.dt)")
    task, plant = cfg.get("task"), cfg.get("plant")
    if isinstance(task, dict) and isinstance(plant, dict) and isinstance(task.get("dt"), (int, float)) \
            and any(isinstance(st, dict) and "task" in _merged_with(st.get("with")) for st in _stages(cfg).values()):
        _check_step(plant, task["dt"], "the task's control step (task.dt)")


def _check_step(plant: dict[str, Any], dt: float, what: str) -> None:
    if isinstance(dt, bool) or not isinstance(plant.get("_target_"), str):
        return
    params = {k: v for k, v in strip_meta(plant).items() if k != "_target_"}
    key, stamp = built_memo_key(f"step|{float(dt)!r}|{what}", plant)
    if passed_before(key, stamp):   # same plant config, code and model files: it passed before
        return
    try:
        built = _plant_instance(plant["_target_"], json.dumps(params, sort_keys=True, default=str))
    except Exception as e:
        raise _named("plant", e, params) from None
    check = getattr(built, "check_control_step", None)   # the plant's own check (plants/base.py)
    if check is not None:
        try:
            check(float(dt), what)
        except ValueError as e:
            raise ConfigError(str(e)) from None
    remember_pass(key, stamp, [plant, list(_plant_files(plant))])


def check_sweep_subdir(subdir: Any, jobs: list[list[str]]) -> None:
    """``hydra.sweep.subdir`` (unresolved) must give each job of a sweep its own directory: it
    names ``${hydra.job.num}`` or ``${hydra.job.id}``, or ``${hydra.job.override_dirname}`` with
    every job's overrides different. Else jobs overwrite each other's output: ConfigError."""
    if not isinstance(subdir, str) or len(jobs) == 1:
        return
    if "hydra.job.num" in subdir or "hydra.job.id" in subdir:
        return
    if "hydra.job.override_dirname" in subdir and jobs and len({tuple(sorted(j)) for j in jobs}) == len(jobs):
        return
    raise ConfigError(f"hydra.sweep.subdir: {subdir!r} resolves to one path for every job of the sweep "
                      "(the jobs would overwrite each other's output); include ${hydra.job.num}, "
                      "e.g. hydra.sweep.subdir='${hydra.job.num}'")


def _plant_files(plant: dict[str, Any]) -> tuple[str, ...]:
    """The model files a plant config reads (for the memo of a passed check), () if unknown."""
    try:
        return _plant_info_checked("plant", plant)[1]
    except Exception:
        return ()

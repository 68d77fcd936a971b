"""What ``plan`` learns from a component's class without running anything: importing a
``_target_``, a plant's actuators and model files, one-line errors naming the key at fault."""
from __future__ import annotations

import importlib
import re
from functools import lru_cache
from typing import Any, cast

from motorlab.pipeline.core.errors import ConfigError, code_error


def _import_target(path: str, where: str):
    mod, _, attr = path.rpartition(".")
    try:
        module = importlib.import_module(mod)
    except ModuleNotFoundError as e:
        if e.name and mod.startswith(e.name):   # the module itself is not there
            raise ConfigError(f"{where}._target_: cannot import {path!r} (no module {e.name!r})") from None
        raise ConfigError(f"{where}._target_: cannot import {path!r}: {code_error(e)}") from None
    except (ValueError, AttributeError) as e:
        raise ConfigError(f"{where}._target_: cannot import {path!r} ({e})") from None
    except Exception as e:   # a syntax or other error in the module's code: its file and line
        raise ConfigError(f"{where}._target_: cannot import {path!r}: {code_error(e)}") from None
    obj = getattr(module, attr, None)
    if obj is None:
        raise ConfigError(f"{where}._target_: cannot import {path!r} (module {mod!r} has no {attr!r})")
    return obj


@lru_cache(maxsize=16)
def _plant_instance(target: str, params_json: str) -> Any:
    """The plant a config describes, built once per (target, params): an MJCF plant compiles its
    model, nothing is simulated."""
    import json

    from hydra.utils import instantiate

    return instantiate({"_target_": target, **json.loads(params_json)}, _convert_="all")


def strip_meta(v: Any) -> Any:
    """A config without Motorlab's own ``_name_`` metadata keys (``_files_``), as instantiated."""
    from motorlab.pipeline.engine.instantiate import strip_meta as strip

    return strip(v)


def _one_line(e: BaseException) -> str:
    lines = [ln.strip() for ln in str(e).strip().splitlines() if ln.strip()]
    return " ".join(lines[:2]) if lines else type(e).__name__


def _named(where: str, e: BaseException, params: dict) -> ConfigError:
    """One line: ``where.key: reason`` (the key the error is about, when it names one)."""
    while e.__cause__ is not None and type(e).__name__ == "InstantiationException":
        e = e.__cause__   # Hydra's wrapper around the constructor's own error
    key, msg = _check_key(e, params), _one_line(e)
    for prefix in (f"{key}: ", f"{key}=", ):
        if key and msg.startswith(prefix) and prefix.endswith(": "):
            msg = msg[len(prefix):]
    return ConfigError(f"{where}{'.' + key if key else ''}: {msg}")


def _check_key(e: BaseException, params: dict) -> str:
    """The parameter an error message is about (the first parameter name it mentions)."""
    msg = str(e)
    lead = re.match(r"(?:\w+: )?(\w+)[:=]", msg)   # "csv: …", "Owner: key=…"
    if lead and lead.group(1) in params:
        return lead.group(1)
    for k in params:
        if re.search(rf"\b{re.escape(k)}\b", msg):
            return k
    return ""


@lru_cache(maxsize=16)
def _plant_info(target: str, params_json: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(actuator names, model files) of a plant config, by the plant's ``check_config``
    classmethod if it has one (see :class:`motorlab.plants.base.Plant`), else by building it (for MJCF
    plants that compiles the model: no simulation)."""
    import json

    cls = _import_target(target, "plant")
    params = json.loads(params_json)
    check = getattr(cls, "check_config", None)
    if check is not None:
        names, files = check(**params)
    else:
        from hydra.utils import instantiate

        plant = instantiate({"_target_": target, **params}, _convert_="all")
        names, files = plant.muscles, plant.model_files()
    return tuple(names), tuple(str(f) for f in files)


def _plant_info_checked(where: str, node: dict[str, Any]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    import json

    params = {k: v for k, v in strip_meta(node).items() if k != "_target_"}
    try:
        return _plant_info(node["_target_"], json.dumps(params, sort_keys=True, default=str))
    except ConfigError:
        raise
    except Exception as e:
        raise _named(where, e, params) from None


def plant_actuators(where: str, node: dict[str, Any]) -> tuple[str, ...]:
    """Actuator names of the plant a config describes, by every check that needs no simulation
    (for MJCF plants: the file exists, parses and compiles as MJCF, the site, actuators and
    keyframe exist). Raises ConfigError naming the parameter at fault."""
    return _plant_info_checked(where, node)[0]


def is_plant(node: dict[str, Any]) -> bool:
    try:
        cls = _import_target(str(node.get("_target_")), "plant")
    except ConfigError:
        return False
    return isinstance(cls, type) and all(hasattr(cls, a) for a in ("settle", "activation_bounds", "model_files"))


def _resolve_actuators(node: Any) -> int:
    """Resolver ``${motorlab_actuators:${plant}}``: the plant's actuator count (0 when the plant
    config is not valid yet: :func:`validate` then names what is wrong)."""
    from omegaconf import DictConfig, OmegaConf

    try:
        cfg = cast(dict[str, Any], OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node)
        return len(plant_actuators("plant", cfg))
    except Exception:
        return 0

"""What ``plan`` learns from a component's class without running anything: importing a
``_target_``, a plant's actuators and model files, one-line errors naming the key at fault."""
from __future__ import annotations

import importlib
import re
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterator, cast

from motorlab.pipeline.core.errors import ConfigError, code_error
from motorlab.pipeline.core.memo import Memo, identity, settled
from motorlab.pipeline.engine.fingerprint import code_stamp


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


_FACTS = Memo("components")   # what plan learnt from a component's class, across processes


def _file_identities(files: list[str]) -> dict[str, Any] | None:
    """{file: identity} of model files and every MJCF file they include or name, or None when
    one changed too recently to be trusted later."""
    from motorlab.pipeline.engine.fingerprint import _mjcf_refs

    out: dict[str, Any] = {}
    todo = [Path(f) for f in files]
    while todo:
        f = todo.pop()
        key = str(f)
        if key in out:
            continue
        try:
            st = f.stat()
        except OSError:
            out[key] = None
            continue
        if not settled(st):
            return None
        out[key] = identity(st)
        if f.suffix.lower() in (".xml", ".mjcf") and f.is_file():
            todo.extend(_mjcf_refs(f))
    return out


def _files_unchanged(idents: Any) -> bool:
    if not isinstance(idents, dict):
        return False
    for f, ident in idents.items():
        try:
            now: Any = identity(Path(f).stat())
        except OSError:
            now = None
        if now != ident:
            return False
    return True


def class_facts(target: str, where: str = "plant") -> dict[str, bool]:
    """``{"plant": …, "check_at_plan": …}`` of a ``_target_``'s class, from the per-user memo
    while its code is unchanged, else by importing it (raises ConfigError when it cannot)."""
    stamp = code_stamp(target)
    hit = _FACTS.get(f"class|{target}", stamp)
    if isinstance(hit, dict):
        return hit
    cls = _import_target(target, where)
    facts = {"plant": isinstance(cls, type) and all(hasattr(cls, a) for a in ("settle", "activation_bounds", "model_files")),
             "check_at_plan": bool(getattr(cls, "_check_at_plan_", False))}
    _FACTS.put(f"class|{target}", stamp, facts)
    return facts


def _named_files(node: Any) -> list[str]:
    """Files a config subtree names, resolved (:func:`~motorlab.pipeline.engine.fingerprint.named_model_files`)."""
    from motorlab.pipeline.engine.fingerprint import named_model_files

    return [str(f.resolve()) for f in named_model_files(node)]


def built_memo_key(where: str, node: dict[str, Any]) -> tuple[str, str]:
    """(memo key, code stamp) of building a component config at plan time."""
    import json

    return (f"built|{where}|{json.dumps(node, sort_keys=True, default=str)}|{json.dumps(_named_files(node))}",
            code_stamp(str(node["_target_"])))


def passed_before(key: str, stamp: str) -> bool:
    """A check that passed for this config and code, with every file it names unchanged."""
    hit = _FACTS.get(key, stamp)
    return isinstance(hit, dict) and _files_unchanged(hit.get("idents"))


def remember_pass(key: str, stamp: str, node: Any) -> None:
    idents = _file_identities(_named_files(node))
    if idents is not None:
        _FACTS.put(key, stamp, {"idents": idents})


def _plant_info(target: str, params_json: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(actuator names, model files) of a plant config, by the plant's ``check_config``
    classmethod if it has one (see :class:`motorlab.plants.base.Plant`), else by building it (for MJCF
    plants that compiles the model: no simulation). Memoised per user while the plant's code and
    every model file it names (MJCF includes too) are unchanged, and while the files the config
    names resolve to the same paths (a relative name can resolve elsewhere when a file appears in
    a place looked at first: :func:`motorlab._paths.file_candidates`)."""
    import json

    return _plant_info_at(target, params_json, tuple(_named_files(json.loads(params_json))))


@lru_cache(maxsize=16)
def _plant_info_at(target: str, params_json: str,
                   resolved: tuple[str, ...]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    import json

    stamp = code_stamp(target)
    key = f"plant|{target}|{params_json}|{json.dumps(list(resolved))}"
    hit = _FACTS.get(key, stamp)
    if isinstance(hit, dict) and _files_unchanged(hit.get("idents")):
        return tuple(hit["names"]), tuple(hit["files"])
    names, files = _plant_info_built(target, params_json)
    idents = _file_identities(list(files))
    if idents is not None:
        _FACTS.put(key, stamp, {"names": list(names), "files": list(files), "idents": idents})
    return names, files


def _plant_info_built(target: str, params_json: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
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
        return _plant_info_at(node["_target_"], json.dumps(params, sort_keys=True, default=str),
                              tuple(_named_files(params)))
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
        return class_facts(str(node.get("_target_")))["plant"]
    except ConfigError:
        return False


_recording: list[list[Any]] = []


@contextmanager
def recording_actuators() -> Iterator[list[Any]]:
    """Within: every ``${motorlab_actuators:…}`` resolved is appended to the yielded list as
    ``[target, params JSON, actuator names]`` (None for one that did not resolve)."""
    got: list[Any] = []
    _recording.append(got)
    try:
        yield got
    finally:
        _recording.remove(got)


def _resolve_actuators(node: Any) -> int:
    """Resolver ``${motorlab_actuators:${plant}}``: the plant's actuator count (0 when the plant
    config is not valid yet: :func:`validate` then names what is wrong)."""
    from omegaconf import DictConfig, OmegaConf

    try:
        cfg = cast(dict[str, Any], OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node)
        names = plant_actuators("plant", cfg)
    except Exception:
        for got in _recording:
            got.append(None)
        return 0
    if _recording:
        import json

        params = {k: v for k, v in strip_meta(cfg).items() if k != "_target_"}
        entry = [cfg["_target_"], json.dumps(params, sort_keys=True, default=str), list(names)]
        for got in _recording:
            got.append(entry)
    return len(names)

"""Composed configs from the per-user memo (pipeline/core/memo.py): a composite's parts (the
thesis has eleven) are composed by Hydra once, and again only when something they were composed
from changed.

An entry holds the resolved job config of one command line (overrides, search path, config
name, working directory, ``MOTORLAB_*`` variables) and what it was composed from: every file
below every file-system directory of the search path (added, removed or changed files all
count), the installed packages (``sys.path``'s directories, for ``pkg://`` sources), the code of
Motorlab's config layer (resolvers) and, for each ``${motorlab_actuators:…}`` it resolved, the
plant config and the actuators it had. A config whose interpolations call anything else
(``${now:}``, ``${oc.env:}``, a resolver of your own, ``${hydra:}`` beyond the job's name and
choices) is composed every time. Configs registered in Python (Hydra's ``ConfigStore``) are not
watched: set ``MOTORLAB_CACHE=off`` while you change such code.
"""
from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from motorlab.pipeline.config.compose import Source, compose, job_config, to_plain, with_searchpath
from motorlab.pipeline.core.memo import Memo, identity, settled

_COMPOSED = Memo("composed")

#: interpolation calls whose value depends only on the config itself (and the plant, recorded)
_PURE = re.compile(r"^(oc\.select|oc\.decode|oc\.create|oc\.dict\.keys|oc\.dict\.values|motorlab_actuators|motorlab_params"
                   r"|hydra:(job\.config_name|job\.name|runtime\.choices\b.*))$")
_CALL = re.compile(r"\$\{\s*([A-Za-z_][\w.]*)\s*:([\w.]*)")


def _key(overrides: list[str], source: Source) -> str:
    from motorlab.pipeline.engine.fingerprint import code_stamp

    env = {k: v for k, v in os.environ.items() if k.startswith("MOTORLAB_") and k != "MOTORLAB_CACHE"}
    return json.dumps({"ov": with_searchpath(list(overrides), list(source.extra)), "primary": source.primary,
                       "name": source.name, "cwd": os.getcwd(), "env": env,
                       "code": code_stamp("motorlab.pipeline.config.compose_memo.compose_plain")},
                      sort_keys=True)


def _pure(full: Any) -> bool:
    """Every interpolation call in the (unresolved) job config is one of :data:`_PURE`."""
    from omegaconf import OmegaConf

    node = OmegaConf.to_container(full, resolve=False)
    assert isinstance(node, dict)
    node.pop("hydra", None)
    stack: list[Any] = [node]
    while stack:
        v = stack.pop()
        if isinstance(v, dict):
            stack.extend(v.values())
        elif isinstance(v, list):
            stack.extend(v)
        elif isinstance(v, str) and "${" in v:
            for name, rest in _CALL.findall(v):
                call = f"{name}:{rest}" if name == "hydra" else name
                if not _PURE.match(call):
                    return False
    return True


def _dirs_of(full: Any) -> list[str]:
    out = []
    for src in full.hydra.runtime.config_sources:
        if src.schema == "file" and src.path and Path(src.path).is_dir():
            out.append(str(Path(src.path).resolve()))
    return out


def _tree(dirs: list[str]) -> dict[str, Any] | None:
    """{file: identity} of every file below ``dirs`` (None if one changed too recently)."""
    out: dict[str, Any] = {}
    for d in dirs:
        for root, subdirs, files in os.walk(d):
            subdirs[:] = sorted(s for s in subdirs if s != "__pycache__")
            for f in files:
                p = os.path.join(root, f)
                try:
                    st = os.stat(p)
                except OSError:
                    continue
                if not settled(st):
                    return None
                out[p] = identity(st)
    return out


def _path_ident() -> Any:
    import sys

    from motorlab.pipeline.engine.fingerprint import _path_identity

    return _path_identity(tuple(sys.path))


def compose_plain(overrides: list[str], source: Source | None = None) -> dict[str, Any]:
    """``to_plain(compose(overrides, source))``, from the memo while nothing it was composed
    from changed."""
    from motorlab.pipeline.config import components

    source = source or Source()
    try:
        key = _key(overrides, source)
        ident = _path_ident()
    except Exception:   # the memo is an optimisation: any doubt composes
        key, ident = None, None
    if key is not None and ident is not None:
        hit = _COMPOSED.get(key, ident)
        if isinstance(hit, dict) and _still(hit):
            return json.loads(hit["plain"])
    full = compose(overrides, source, with_hydra=True)
    dirs = _dirs_of(full)
    pure = key is not None and ident is not None and _pure(full)
    with components.recording_actuators() as plants:
        plain = to_plain(job_config(full))
    if pure and None not in plants:   # None: a plant config that did not resolve
        tree = _tree(dirs)
        try:
            # key order kept: it is the order of stages, controllers and table rows
            text = json.dumps(plain, allow_nan=False) if tree is not None else None
        except (TypeError, ValueError):
            text = None
        if text is not None and _same_ordered(json.loads(text), plain):   # every value and order kept
            _COMPOSED.put(str(key), ident, {"plain": text, "dirs": dirs, "tree": tree, "plants": plants})
    return plain


def _still(hit: dict[str, Any]) -> bool:
    """The files and plants an entry was composed from are as they were."""
    from motorlab.pipeline.config import components

    dirs = hit.get("dirs")
    if not isinstance(dirs, list) or _tree(dirs) != hit.get("tree"):
        return False
    for target, params_json, names in hit.get("plants") or []:
        try:
            if list(components._plant_info(target, params_json)[0]) != list(names):
                return False
        except Exception:
            return False
    return True


def _same_ordered(a: Any, b: Any) -> bool:
    """Equal, with every mapping's keys in the same order (``==`` on dicts ignores order)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return list(a) == list(b) and all(_same_ordered(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_ordered(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b

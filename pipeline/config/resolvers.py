"""Motorlab's OmegaConf resolvers, registered once (by :mod:`motorlab.pipeline.config.compose`):
``${motorlab_uid:}`` (distinct run / sweep directories even for two launches in the same second)
``${motorlab_actuators:${plant}}`` (the design's dimension = the plant's actuator count) and
``${motorlab_params:${design}}`` (a component's parameters as plain data: its config without
``_target_``, for a stage that reads a component's options rather than the built object — the
``design_range`` stage draws its pilot from the design's options)."""
from __future__ import annotations

import os
import uuid
from typing import Any

from omegaconf import OmegaConf

_UID = f"{os.getpid()}-{uuid.uuid4().hex[:6]}"


def _actuators(node: Any) -> int:
    # imported on use so that composing stays light for --cfg / --info / completion
    from motorlab.pipeline.config.components import _resolve_actuators

    return _resolve_actuators(node)


def _params(node: Any) -> Any:
    d = OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node
    if not isinstance(d, dict):
        return d
    # a config node, not a dict: OmegaConf.resolve() can put a node in place of a string
    return OmegaConf.create({k: v for k, v in d.items() if k != "_target_"})


def register() -> None:
    if not OmegaConf.has_resolver("motorlab_uid"):
        OmegaConf.register_new_resolver("motorlab_uid", lambda: _UID, use_cache=True)
    if not OmegaConf.has_resolver("motorlab_actuators"):
        OmegaConf.register_new_resolver("motorlab_actuators", _actuators)
    if not OmegaConf.has_resolver("motorlab_params"):
        OmegaConf.register_new_resolver("motorlab_params", _params)

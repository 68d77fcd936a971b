"""Motorlab's OmegaConf resolvers, registered once (by :mod:`motorlab.pipeline.config.compose`):
``${motorlab_uid:}`` (distinct run / sweep directories even for two launches in the same second)
and ``${motorlab_actuators:${plant}}`` (the design's dimension = the plant's actuator count)."""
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


def register() -> None:
    if not OmegaConf.has_resolver("motorlab_uid"):
        OmegaConf.register_new_resolver("motorlab_uid", lambda: _UID, use_cache=True)
    if not OmegaConf.has_resolver("motorlab_actuators"):
        OmegaConf.register_new_resolver("motorlab_actuators", _actuators)

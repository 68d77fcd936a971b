"""Components by their config files: ``controller("passive")`` is ``conf/controller/passive.yaml``
(with its ``defaults:`` inheritance) instantiated — the one definition of the thesis's presets.

For tests, benchmarks and notebooks; the pipeline itself composes groups through Hydra.
"""
from __future__ import annotations

from typing import Any, cast

__all__ = ["options", "component_config", "component", "controller"]


def options(group: str) -> list[str]:
    """The options of a config group: the names of ``conf/<group>/*.yaml``."""
    from motorlab.pipeline.core.paths import conf_dir

    return sorted(p.stem for p in (conf_dir() / group).glob("*.yaml"))


def component_config(group: str, name: str, *overrides: str) -> dict[str, Any]:
    """The resolved config of ``group=name`` (plus Hydra ``overrides`` such as ``plant.site=x``)."""
    from omegaconf import OmegaConf

    from motorlab.pipeline.config.compose import compose

    cfg = compose([f"{group}={name}", *overrides])
    node = OmegaConf.to_container(cfg[group], resolve=True)
    assert isinstance(node, dict)
    return cast(dict[str, Any], node)


def component(group: str, name: str, *overrides: str, **params: Any) -> Any:
    """``group=name`` instantiated, with constructor parameters replaced by ``params``."""
    from motorlab.pipeline.engine.instantiate import instantiate

    return instantiate({**component_config(group, name, *overrides), **params})


def controller(name: str, **params: Any):
    """One of ``conf/controller/*.yaml`` (e.g. the thesis's five) as a controller object."""
    return component("controller", name, **params)

"""Instantiation of ``_target_`` subtrees (Hydra's ``instantiate``), shared by the engine's
in-process stages and the executors' workers. Importing it pulls in neither the Hydra edge
(:mod:`motorlab.pipeline.cli.app`) nor the engine, so ``engine → executors → instantiate`` has no cycle."""
from __future__ import annotations

from typing import Any

HYDRA_RESERVED = {"_target_", "_recursive_", "_convert_", "_partial_", "_args_"}


def strip_meta(v: Any) -> Any:
    """Drop Motorlab's own ``_name_`` metadata keys (e.g. ``_files_``) before instantiation."""
    if isinstance(v, dict):
        return {k: strip_meta(x) for k, x in v.items()
                if not (k.startswith("_") and k.endswith("_") and k not in HYDRA_RESERVED)}
    if isinstance(v, list):
        return [strip_meta(x) for x in v]
    return v


def instantiate(v: Any) -> Any:
    from hydra.utils import instantiate as hy

    if isinstance(v, dict) and "_target_" in v:
        return hy(strip_meta(v), _convert_="all")
    if isinstance(v, list):
        return [instantiate(x) for x in v]
    if isinstance(v, dict):
        return {k: instantiate(x) for k, x in v.items()}
    return v

"""Composition: where configs come from (primary dir, ``--config-dir``, ``hydra.searchpath``, the
project's entries) and composing one, as Hydra's run would. Light on purpose: no engine, no numpy,
so flags that only show a config (``--cfg``, ``--info``, ``-sc``) start fast."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from omegaconf import DictConfig, OmegaConf, open_dict

from motorlab.pipeline.config import resolvers
from motorlab.pipeline.core import paths
from motorlab.pipeline.core.legacy import upgrade_names
from motorlab.pipeline.core.paths import conf_dir

resolvers.register()


def to_plain(cfg: DictConfig) -> dict[str, Any]:
    c = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
    assert isinstance(c, dict)
    c.pop("hydra", None)
    return upgrade_names(c)


# -- where configs come from ------------------------------------------------------------------------
def _key(o: str) -> str:
    return o.lstrip("+~").partition("=")[0]


def _quote(entry: str) -> str:
    return "'" + entry.replace("\\", "\\\\").replace("'", "\\'") + "'"


def user_searchpath(overrides: list[str]) -> list[str]:
    """The entries of a ``hydra.searchpath=[…]`` override on the command line (the last one wins)."""
    entries: list[str] = []
    for o in overrides:
        if _key(o) == "hydra.searchpath":
            from hydra.core.override_parser.overrides_parser import OverridesParser

            v = OverridesParser.create().parse_override(o).value()
            entries = [str(x) for x in (v if isinstance(v, list) else [v])]
    return entries


def with_searchpath(overrides: list[str], extra: list[str] | None = None) -> list[str]:
    """The overrides with one ``hydra.searchpath`` holding ``extra`` (e.g. ``--config-dir``), the
    project's entries (:func:`motorlab.pipeline.core.paths.project_search_path`) and the user's own
    ``hydra.searchpath`` — the one place both pre-validation and the Hydra run get their search
    path from. Unchanged when there is nothing to add."""
    entries = list(extra or []) + list(paths.project_search_path()) + user_searchpath(overrides)
    rest = [o for o in overrides if _key(o) != "hydra.searchpath"]
    if not entries:
        return rest
    seen: list[str] = []
    for e in entries:
        if e not in seen:
            seen.append(e)
    return rest + ["hydra.searchpath=[" + ",".join(_quote(e) for e in seen) + "]"]


@dataclass(frozen=True)
class Source:
    """Where a config is composed from: the primary config dir and name, and extra search-path
    entries (``file://DIR`` from ``--config-dir``; the rest come from :func:`with_searchpath`)."""

    primary: str | None = None       # None: Motorlab's conf/ (pipeline.paths.conf_dir)
    name: str = "config"
    extra: tuple[str, ...] = ()

    @classmethod
    def of_job(cls) -> "Source":
        """The source of the running Hydra job (for composing a composite's parts inside it)."""
        from hydra.core.hydra_config import HydraConfig

        hc = HydraConfig.get()
        primary, extra = None, []
        for src in hc.runtime.config_sources:
            if src.provider == "main" and src.schema == "file":
                primary = src.path
            elif src.provider == "command-line" and src.schema == "file":
                extra.append(f"file://{src.path}")
        return cls(primary=primary, name=str(hc.job.config_name or "config"), extra=tuple(extra))


def compose(overrides: list[str], source: Source | None = None, *, with_hydra: bool = False,
            resolve: bool = True) -> DictConfig:
    """Compose the root config with overrides (also from inside a running Hydra job).

    Interpolations are resolved as Hydra's run would (``${hydra:job.config_name}`` included)
    unless ``resolve`` is false (pre-validation reads which keys the stage graph interpolates);
    the ``hydra`` node is dropped unless ``with_hydra`` (then it is returned unresolved)."""
    from hydra import compose as hcompose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig

    source = source or Source()
    ov = with_searchpath(list(overrides), list(source.extra))
    gh = GlobalHydra.instance()
    saved = gh.hydra if gh.is_initialized() else None
    saved_hc = HydraConfig.instance().cfg
    if saved is not None:
        gh.clear()
    try:
        with initialize_config_dir(config_dir=str(source.primary or conf_dir()), version_base=None,
                                   job_name="motorlab"):
            cfg = hcompose(config_name=source.name, overrides=ov, return_hydra_config=True)
            if with_hydra:
                return cfg
            return job_config(cfg, resolve=resolve)
    finally:
        if saved is not None:
            GlobalHydra.instance().initialize(saved)
        HydraConfig.instance().cfg = saved_hc


def job_config(cfg: DictConfig, *, resolve: bool = True) -> DictConfig:
    """The job's config from a config composed ``with_hydra`` (in place: its ``hydra`` node is
    dropped, interpolations resolved as in :func:`compose`), so that a caller that needs both
    the ``hydra`` node and the job's config composes once."""
    from hydra.core.hydra_config import HydraConfig

    saved_hc = HydraConfig.instance().cfg
    try:
        HydraConfig.instance().set_config(cfg)
        with open_dict(cfg):
            del cfg["hydra"]
        if resolve:
            OmegaConf.resolve(cfg)
        return cfg
    finally:
        HydraConfig.instance().cfg = saved_hc


def group_options(group: str, source: Source | None = None) -> list[str]:
    """The options of a config group (e.g. every experiment), from the same search path."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    source = source or Source()
    if GlobalHydra.instance().is_initialized():
        return []
    with initialize_config_dir(config_dir=str(source.primary or conf_dir()), version_base=None,
                               job_name="motorlab"):
        return sorted(GlobalHydra.instance().config_loader().get_group_options(group))

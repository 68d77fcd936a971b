"""One-line config errors that point the right way.

Hydra's composition errors are long (every option, then the config search path) and advise
``+key=value`` for a misspelt key, which only moves the error. :func:`explain` turns them into one
line naming what is wrong, what is allowed and the nearest match (``difflib``); it never suggests
``+``. :func:`nearest` is the shared "did you mean" used by the other checks."""
from __future__ import annotations

import difflib
import re
from typing import Iterable

_MISSING = re.compile(r"Could not find '([^']+)'")
_OVERRIDE = re.compile(r"Could not override '([^']+)'")
_MERGE_KIND = re.compile(r"Error merging override (\S+?)=(.*?)\n\s*Cannot merge (DictConfig|ListConfig) with "
                         r"(DictConfig|ListConfig)", re.S)
_NOT_IN_DEFAULTS = re.compile(r"Could not override '([^']+)'\. No match in the defaults list\.\s*"
                              r"(?:To append to your default list use \+\S+?=(\S*))?")


def nearest(word: str, choices: Iterable[str]) -> str | None:
    """The closest of ``choices`` to ``word`` (difflib, cutoff 0.6), or None."""
    got = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return got[0] if got else None


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` or ``""``."""
    m = nearest(word, choices)
    return f"; did you mean {m!r}?" if m else ""


def _listing(items: list[str], limit: int = 30) -> str:
    shown = ", ".join(items[:limit])
    return shown + (f", … (+{len(items) - limit})" if len(items) > limit else "")


def _missing_option(e: BaseException) -> str | None:
    m = _MISSING.search(str(e))
    if not m:
        return None
    path = m.group(1)
    group, _, option = path.rpartition("/")
    options = sorted(str(o) for o in (getattr(e, "options", None) or []))
    if not group:
        return f"config {path!r} not found"
    if not options:
        return f"{group}={option}: no config group {group!r} has option {option!r}"
    return (f"{group}={option}: unknown option of group {group!r} (options: {_listing(options)})"
            f"{did_you_mean(option, options)}")


def _keys_of(node) -> list[str] | None:
    try:
        return [str(k) for k in node.keys() if str(k) != "hydra"]
    except Exception:
        return None


def _unknown_key(e: BaseException, groups: Iterable[str] = ()) -> str | None:
    m = _OVERRIDE.search(str(e))
    cause = e.__cause__ or e.__context__
    if not m or cause is None:
        return None
    full = m.group(1)
    parent = getattr(cause, "parent_node", None)
    missing = str(getattr(cause, "key", None) or full.rpartition(".")[2])
    # the node the missing key was looked up in: everything of `full` before `missing`
    head = full[: full.rfind(missing)].rstrip(".") if missing in full else full.rpartition(".")[0]
    keys = _keys_of(parent) if parent is not None else None
    where = f"config node {head!r}" if head else "the root config"
    if keys is not None and not keys and head:
        return f"{full}: {head!r} is a value, not a mapping; it has no key {missing!r}"
    if not head:
        keys = sorted(set(keys or []) | set(groups))
    keys = sorted(keys or [])
    return (f"{full}: unknown key {missing!r} of {where} (keys: {_listing(keys)})"
            f"{did_you_mean(missing, keys)}")


def _not_in_defaults(e: BaseException) -> str | None:
    """``ch5=x`` where the composed config does not select group ``ch5`` at all."""
    m = _NOT_IN_DEFAULTS.search(str(e))
    if not m:
        return None
    group, value = m.group(1), m.group(2) or ""
    options = group_option_names(group)
    if not options:
        return None   # not a group: an unknown key (handled by _unknown_key)
    return (f"{group}={value}: config group {group!r} is not selected by this config (options: "
            f"{_listing(options)}){did_you_mean(value, options)}; an experiment that uses it "
            f"selects it, or add it with +{group}=<option>")


def _merge_kind(e: BaseException) -> str | None:
    """``key={…}`` over a list (or ``key=[…]`` over a mapping): Hydra merges an override into the
    node, and a mapping does not merge into a list. Name both kinds and the two ways out."""
    cause = e.__cause__ or e.__context__
    m = _MERGE_KIND.search(f"{e}\n{cause}" if cause is not None else str(e))
    if not m:
        return None
    key, value, given, node = m.groups()
    kinds = {"DictConfig": "a mapping", "ListConfig": "a list"}
    wrap = f" (a list of one: {key}=[{value}])" if given == "DictConfig" else ""
    return (f"{key}={value}: {kinds[given]} cannot be merged into {key}, which is {kinds[node]}; "
            f"give {kinds[node]}{wrap}, or replace the node: ~{key} +{key}={value}")


def group_option_names(group: str) -> list[str]:
    from motorlab.pipeline.config.compose import group_options

    try:
        return group_options(group)
    except Exception:
        return []


def explain(e: BaseException, groups: Iterable[str] = ()) -> str | None:
    """One line for a Hydra composition error (unknown option, unknown key), else None.
    ``groups``: the config groups, suggested beside the root keys for a misspelt group."""
    name = type(e).__name__
    if name == "MissingConfigException":
        return _missing_option(e)
    if name == "ConfigCompositionException":
        return _not_in_defaults(e) or _merge_kind(e) or _unknown_key(e, groups)
    return None


def config_groups(primary: str | None = None) -> list[str]:
    """The top-level config groups on Motorlab's search path (for "did you mean" on a group)."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from motorlab.pipeline.core.paths import conf_dir

    if GlobalHydra.instance().is_initialized():
        return []
    try:
        with initialize_config_dir(config_dir=str(primary or conf_dir()), version_base=None,
                                   job_name="motorlab"):
            loader = GlobalHydra.instance().config_loader()
            return sorted(g for g in loader.list_groups("") if g != "hydra")
    except Exception:
        return []

"""The remotes a project knows: ``.motorlab/config`` beside its pyproject.toml (never
pyproject.toml itself), read, written, added to and removed from."""
from __future__ import annotations

import json
import logging
import os
import tomllib
import uuid
from pathlib import Path
from typing import Any

from motorlab.pipeline.core import bounded
from motorlab.pipeline.store.remote_fs import (
    CONFIG_DIR,
    CONFIG_FILE,
    REMOTE_NAME,
    REMOTE_NAME_RULE,
    RemoteError,
    check_remote_name,
    parse_url,
)
from motorlab.pipeline.store.store import MAX_RECORD, _read_nofollow

log = logging.getLogger("motorlab.remote")


# -- configuration ---------------------------------------------------------------------------
def config_path(start: Path | None = None) -> Path:
    """``.motorlab/config`` beside the project's pyproject.toml, else in the working directory."""
    from motorlab.pipeline.core.project import find_project

    project = find_project(start)
    base = project.root if project is not None else (start or Path.cwd()).absolute()
    return base / CONFIG_DIR / CONFIG_FILE


def _load(p: Path) -> dict[str, Any]:
    """``.motorlab/config`` parsed (bounded size and depth); RemoteError naming the file."""
    try:
        return bounded.loads_toml(_read_nofollow(p, MAX_RECORD + 1)[0], str(p), MAX_RECORD)
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, ValueError) as e:
        raise RemoteError(f"{p}: cannot read it as a Motorlab config ({str(e)[:200]})") from None
    except OSError as e:
        raise RemoteError(f"{p}: cannot read it ({e.strerror or e})") from None


def _table(p: Path, data: dict[str, Any]) -> dict[str, str]:
    table = data.get("remotes", {})
    if not isinstance(table, dict):
        raise RemoteError(f"{p}: [remotes] must be a table of NAME = {{url = \"...\"}}")
    out = {}
    for name, v in table.items():
        url = v.get("url") if isinstance(v, dict) else v
        if not REMOTE_NAME.match(name) or not isinstance(url, str):
            raise RemoteError(f"{p}: remote {name!r} is not NAME = {{url = \"...\"}} "
                              f"(a name is {REMOTE_NAME_RULE}); fix or remove it")
        out[name] = url
    return out


def read_config(start: Path | None = None) -> dict[str, Any]:
    """{"default": NAME | None, "remotes": {NAME: URL}} from ``.motorlab/config``."""
    remotes: dict[str, str] = {}
    default = None
    p = config_path(start)
    if p.is_file():
        data = _load(p)
        remotes = _table(p, data)
        if isinstance(data.get("default"), str):
            default = data["default"]
    if default not in remotes:
        default = next(iter(remotes), None)
    return {"default": default, "remotes": remotes}


def _toml_str(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)   # a JSON string is a TOML basic string


def write_config(cfg: dict[str, Any], start: Path | None = None) -> Path:
    """Write ``.motorlab/config`` atomically (temp file + rename). Holds names and URLs only."""
    p = config_path(start)
    lines = ["# Motorlab remotes (motorlab remote add/list/remove). No credentials here: each",
             "# backend reads its own environment and config files (AWS_*, ~/.aws, gcloud).", ""]
    if cfg.get("default"):
        lines.append(f"default = {_toml_str(cfg['default'])}")
        lines.append("")
    for name, url in cfg["remotes"].items():
        lines += [f"[remotes.{check_remote_name(name)}]", f"url = {_toml_str(url)}", ""]
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}")
    try:
        tmp.write_text("\n".join(lines), encoding="utf-8")
        os.replace(tmp, p)
    finally:
        if tmp.exists():
            tmp.unlink()
    return p


def file_remotes(start: Path | None = None) -> dict[str, str]:
    """The remotes of ``.motorlab/config`` only (what ``remote remove`` can remove)."""
    p = config_path(start)
    return _table(p, _load(p)) if p.is_file() else {}


def _file_default(p: Path) -> str | None:
    d = _load(p).get("default") if p.is_file() else None
    return d if isinstance(d, str) else None


def add_remote(name: str, url: str, *, default: bool = False, start: Path | None = None) -> Path:
    check_remote_name(name)
    parse_url(name, url)   # refuse a bad URL (or one with credentials) before anything is written
    cfg = read_config(start)
    mine = file_remotes(start)
    if name in cfg["remotes"] and name in mine:
        raise RemoteError(f"remote {name} already exists ({cfg['remotes'][name]}); "
                          f"`motorlab remote remove {name}` first")
    mine[name] = url
    p = config_path(start)
    dflt = _file_default(p)
    if default or not (dflt or cfg["default"]):
        dflt = name
    return write_config({"default": dflt, "remotes": mine}, start)


def remove_remote(name: str, start: Path | None = None) -> Path:
    mine = file_remotes(start)
    check_remote_name(name)
    if name not in mine:
        raise RemoteError(f"no remote named {name!r} in {config_path(start)} "
                          f"(remotes: {', '.join(read_config(start)['remotes']) or 'none'})")
    del mine[name]
    p = config_path(start)
    d = _file_default(p)
    dflt = d if d in mine else next(iter(mine), None)
    return write_config({"default": dflt, "remotes": mine}, start)

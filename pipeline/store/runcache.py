"""The run-cache: ``remote.pull`` / ``remote.push`` in a run's config (the remote consulted before
computing, results pushed after)."""
from __future__ import annotations

import logging
from typing import Any

from motorlab.pipeline.store.remote import Remote, resolve
from motorlab.pipeline.store.remote_fs import RemoteError, check_remote_name, parse_url, redact
from motorlab.pipeline.store.store import (
    Store,
)

log = logging.getLogger("motorlab.remote")


# -- the run-cache (remote.pull / remote.push in the config) ----------------------------------
class RunCache:
    """What an Engine uses: look missing stages up on the remote, send commits to it."""

    def __init__(self, remote: Remote, pull: bool, push: bool):
        self.remote, self.pull_on, self.push_on = remote, pull, push
        self.disabled: str | None = None

    def _guard(self, what: str, fn, *a):
        if self.disabled:
            return None
        try:
            return fn(*a)
        except RemoteError as e:   # the run goes on locally; said once
            self.disabled = str(e)
            log.error("%s; %s disabled for this run", e, what)
            return None

    def fetch(self, store: Store, keys: list[str]) -> list[str]:
        """Pull what the remote holds of ``keys``; returns the keys now in the local store."""
        if not self.pull_on or not keys:
            return []
        res = self._guard("remote.pull", self.remote.pull, store, keys)
        if res is None:
            return []
        for k, why in res.refused.items():
            log.warning("remote %s: entry %s refused (%s); it will be recomputed", self.remote.name, k[:12], why)
        return res.transferred

    def send(self, store: Store, keys: list[str]) -> None:
        if self.push_on and keys:
            res = self._guard("remote.push", self.remote.push, store, keys)
            if res is not None and res.transferred:
                log.info("pushed %d entr%s to remote %s", len(res.transferred),
                         "y" if len(res.transferred) == 1 else "ies", self.remote.name)

    def send_record(self, relpath: str, data: bytes) -> None:
        if self.push_on and relpath.startswith("sweeps/"):
            self._guard("remote.push", self.remote.put_record, relpath, data)


REMOTE_KEYS = ("name", "url", "pull", "push")


def check_block(block: Any) -> None:
    """The config's ``remote:`` block (schema check; ConfigError-like ValueError in one line)."""
    from motorlab.pipeline.core.errors import ConfigError

    if block is None:
        return
    if not isinstance(block, dict):
        raise ConfigError(f"remote: expected a mapping with keys {', '.join(REMOTE_KEYS)}, got {block!r}")
    unknown = sorted(set(block) - set(REMOTE_KEYS))
    if unknown:
        raise ConfigError(f"remote.{unknown[0]}: unknown key (allowed: {', '.join(REMOTE_KEYS)})")
    for k in ("pull", "push"):
        if not isinstance(block.get(k, False), bool):
            raise ConfigError(f"remote.{k}: expected true or false, got {block.get(k)!r}")
    for k in ("name", "url"):
        v = block.get(k)
        if v is not None and not (isinstance(v, str) and v):
            raise ConfigError(f"remote.{k}: expected a string or null, got {redact(repr(v))}")
    try:
        if block.get("name") is not None:
            check_remote_name(block["name"])
        if block.get("url") is not None:
            parse_url(block.get("name") or "url", block["url"])   # credentials in it: refused here
    except RemoteError as e:
        raise ConfigError(f"remote.{'url' if block.get('url') is not None else 'name'}: {e}") from None


def run_cache(plain: dict[str, Any]) -> RunCache | None:
    """The RunCache the config asks for (``remote.pull`` / ``remote.push``), else None."""
    block = plain.get("remote") or {}
    if not isinstance(block, dict) or not (block.get("pull") or block.get("push")):
        return None
    check_block(block)
    return RunCache(resolve(block.get("name"), block.get("url")), bool(block.get("pull")), bool(block.get("push")))


def attach(store: Store, plain: dict[str, Any]) -> Store:
    """Give ``store`` the run-cache of the config (``store.remote``; None when off)."""
    store.remote = run_cache(plain)
    return store

"""A per-user memo of facts derived from files, so that a process need not derive them again.

Each entry is keyed by the identity of the files it was derived from — size, modification and
change times (nanoseconds) and inode, the stat data git's index trusts — and is used only while
those are unchanged. A file changed less than :data:`RACY_S` seconds before it was read is not
memoised (a later change within the same clock tick could repeat its timestamps: git's "racily
clean" entries), and ``ctime`` cannot be set back by tools that preserve ``mtime``. So a memo can
save a process work, never change what it computes: on any doubt the fact is derived again.

Where: ``$MOTORLAB_CACHE`` (``off`` disables every memo), else ``$XDG_CACHE_HOME/motorlab``,
else ``~/.cache/motorlab``. One JSON file per memo, written atomically when the process exits;
an unreadable or unwritable cache is ignored.
"""
from __future__ import annotations

import atexit
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

#: a file changed this recently is not memoised (its identity could still repeat)
RACY_S = 2.0
#: entries kept per memo (the oldest go first)
MAX_ENTRIES = 20_000
_VERSION = 1


_dirs: dict[tuple[str | None, ...], Path | None] = {}


def cache_dir() -> Path | None:
    """The memo directory, or None when memos are off."""
    env = os.environ.get("MOTORLAB_CACHE")
    xdg = os.environ.get("XDG_CACHE_HOME")
    where = (env, xdg, os.environ.get("HOME"))
    if where not in _dirs:
        if env is not None:
            _dirs[where] = None if env.strip().lower() in ("off", "0", "false", "no", "") else Path(env)
        else:
            _dirs[where] = Path(xdg) / "motorlab" if xdg else Path.home() / ".cache" / "motorlab"
    return _dirs[where]


def identity(st: os.stat_result) -> list[int]:
    return [st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino]


def settled(st: os.stat_result) -> bool:
    """The file last changed long enough ago for its identity to be trusted later."""
    return time.time_ns() - max(st.st_mtime_ns, st.st_ctime_ns) > RACY_S * 1e9


class Memo:
    """``{key: [identity, value]}`` in one JSON file, loaded on first use."""

    _all: list["Memo"] = []

    def __init__(self, name: str) -> None:
        self.name = name
        self._data: dict[str, list[Any]] | None = None
        self._dirty = False
        self._dir: Path | None = None
        Memo._all.append(self)

    def _load(self) -> dict[str, list[Any]]:
        d = cache_dir()
        if self._data is None or d != self._dir:
            self._dir, self._data = d, {}
            if d is not None:
                try:
                    raw = json.loads((d / f"{self.name}.json").read_text(encoding="utf-8"))
                    if isinstance(raw, dict) and raw.get("v") == _VERSION and isinstance(raw.get("entries"), dict):
                        self._data = raw["entries"]
                except (OSError, ValueError):
                    pass
        return self._data

    def get(self, key: str, ident: Any) -> Any | None:
        """The value memoised for ``key`` if it was derived from ``ident``, else None."""
        e = self._load().get(key)
        if isinstance(e, list) and len(e) == 2 and e[0] == ident:
            return e[1]
        return None

    def put(self, key: str, ident: Any, value: Any) -> None:
        data = self._load()
        if self._dir is None:
            return
        data.pop(key, None)   # re-inserted last: the newest entries are kept when trimming
        data[key] = [ident, value]
        self._dirty = True

    def flush(self) -> None:
        if not self._dirty or self._data is None or self._dir is None:
            return
        entries = self._data
        if len(entries) > MAX_ENTRIES:
            entries = dict(list(entries.items())[-MAX_ENTRIES:])
        try:
            self._dir.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self._dir, prefix=f".{self.name}.", suffix=".tmp")
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump({"v": _VERSION, "entries": entries}, f, separators=(",", ":"))
            os.replace(tmp, self._dir / f"{self.name}.json")
            self._dirty = False
        except OSError:
            try:
                os.unlink(tmp)
            except (OSError, UnboundLocalError):
                pass


@atexit.register
def _flush_all() -> None:
    for m in Memo._all:
        m.flush()

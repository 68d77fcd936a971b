"""The faults of ``_inject.py``, applied in this process by :func:`apply`, and in every stage
worker a run starts (``executor.stages``; pipeline/engine/concurrent.py): the disk, the store
and the GC race are the same for every process of a run, so a fault injected into a run holds in
its workers too (each worker process applies it when it starts, before it runs anything)."""
from __future__ import annotations

import errno
import os
import sys
from pathlib import Path

store_root = os.path.realpath(os.environ.get("MOTORLAB_STORE", "/nonexistent"))


def _under(path) -> bool:
    try:
        p = os.path.realpath(os.fspath(path))
    except TypeError:
        return False
    return p == store_root or p.startswith(store_root + os.sep)


def apply(mode: str) -> None:
    if mode.startswith("delete-between:"):
        from motorlab.pipeline.store import store as st

        stage = mode.split(":", 1)[1]
        orig_load = st.Store.load
        done: set[str] = set()

        def load(self, key, **kw):
            m = self.manifest(key)
            if m and m.get("stage") == stage and key not in done:
                done.add(key)
                for o in m["outputs"]:
                    self._obj(o["digest"]).unlink(missing_ok=True)
                print(f"inject: deleted the blobs of {stage} between check and open", file=sys.stderr)
            return orig_load(self, key, **kw)

        st.Store.load = load

    elif mode.startswith("hold-first-load:"):
        import time

        from motorlab.pipeline.store import store as st

        gate = Path(mode.split(":", 1)[1])
        orig_load = st.Store.load
        held: list[bool] = []

        def load(self, key, **kw):
            if not held:
                held.append(True)
                (gate / "held").touch()
                t0 = time.time()
                while not (gate / "release").exists() and time.time() - t0 < 120:
                    time.sleep(0.02)
            return orig_load(self, key, **kw)

        st.Store.load = load

    elif mode == "erofs":
        import builtins
        import io

        def deny(*paths):
            for p in paths:
                if isinstance(p, (str, bytes, os.PathLike)) and _under(p):
                    raise OSError(errno.EROFS, os.strerror(errno.EROFS), os.fspath(p))

        real_open, real_os_open = builtins.open, os.open

        def b_open(file, mode="r", *a, **k):
            if any(c in mode for c in "wax+"):
                deny(file)
            return real_open(file, mode, *a, **k)

        def o_open(path, flags, *a, **k):
            if flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_APPEND):
                deny(path)
            return real_os_open(path, flags, *a, **k)

        builtins.open = io.open = b_open
        os.open = o_open
        for name in ("mkdir", "makedirs", "rmdir", "unlink", "remove", "link", "symlink", "utime", "chmod"):
            real = getattr(os, name)

            def wrap(*a, _real=real, **k):
                deny(*a[:2])
                return _real(*a, **k)

            setattr(os, name, wrap)
        for name in ("rename", "replace"):
            real = getattr(os, name)

            def wrap2(src, dst, *a, _real=real, **k):
                deny(src, dst)
                return _real(src, dst, *a, **k)

            setattr(os, name, wrap2)

    elif mode == "enospc" or mode.startswith("enospc:"):
        from motorlab.pipeline.store import store as st

        stage = mode.partition(":")[2] or None
        real_write = st._write_file
        current: list[str] = []
        orig_commit = st.Store.commit

        def commit(self, key, kind, parts, meta):
            current.append(meta.get("stage", "?"))
            try:
                return orig_commit(self, key, kind, parts, meta)
            finally:
                current.pop()

        def write_file(path, data):
            if current and (stage is None or current[-1] == stage) and _under(path) and len(data) > 4096:
                fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)  # a partial file is left
                os.write(fd, data[: len(data) // 2])
                os.close(fd)
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
            return real_write(path, data)

        st.Store.commit = commit
        st._write_file = write_file
    elif mode.startswith("enospc-after:"):
        budget = [int(mode.split(":", 1)[1])]
        store_fds: set[int] = set()
        real_open, real_write, real_close = os.open, os.write, os.close

        def o_open(path, flags, *a, **k):
            fd = real_open(path, flags, *a, **k)
            if flags & (os.O_WRONLY | os.O_RDWR) and _under(path):
                store_fds.add(fd)
            return fd

        def o_write(fd, data):
            if fd in store_fds:
                n = len(data)
                if n > budget[0]:
                    if budget[0] > 0:          # a partial write fills the disk, then ENOSPC
                        k = real_write(fd, bytes(memoryview(data)[: budget[0]]))
                        budget[0] -= k
                        return k
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                budget[0] -= n
            return real_write(fd, data)

        def o_close(fd):
            store_fds.discard(fd)
            return real_close(fd)

        os.open, os.write, os.close = o_open, o_write, o_close
    else:
        raise SystemExit(f"unknown mode {mode!r}")



def install_in_workers(mode: str) -> None:
    """Make every stage worker of this run apply ``mode`` first (the worker's entry point is
    looked up in the concurrent module when a worker starts; spawn sends it by name)."""
    from motorlab.pipeline.engine import concurrent

    os.environ["MOTORLAB_TEST_FAULT"] = mode
    concurrent._worker = worker


def worker(*args):
    from motorlab.pipeline.engine import concurrent

    apply(os.environ["MOTORLAB_TEST_FAULT"])
    return concurrent.__dict__["_worker"](*args)

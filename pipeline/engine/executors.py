"""Executors for sharded stages: chunks of a large input computed in parallel.

``local`` runs chunks in worker processes (``workers: 1`` runs them in-process); ``ray`` runs them
as Ray tasks (a local Ray instance, or a cluster with ``address``). Workers get the stage's plain
config and instantiate it themselves, so nothing unpicklable crosses a process boundary; the
parent commits each chunk to the store as it completes, so a crash loses at most the chunks in
flight.

No orphans: every local worker watches its parent and exits when the parent dies, however it
dies (SIGKILL included) — on Linux through ``prctl(PR_SET_PDEATHSIG)``, everywhere through a
watchdog thread that polls ``getppid()`` (the fallback elsewhere). When
the parent stops iterating (an exception, KeyboardInterrupt) it terminates its workers itself.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
import warnings
from typing import Any, Callable, Iterator

import numpy as np


def run_chunk(run: str, params: dict[str, Any], fixed: dict[str, Any], shard_kw: str,
              chunk: np.ndarray) -> tuple[dict[str, Any], list[tuple]]:
    """Executed in a worker: instantiate the stage's config, call the function on one chunk.

    Returns the chunk's arrays and the warnings the call raised, as picklable
    ``(category, message, filename, lineno)`` tuples: the parent re-issues them inside the
    stage's :class:`~motorlab.pipeline.engine.progress.StageWarnings`, so a sharded stage's
    library warnings are counted like an unsharded one's, wherever its chunks ran."""
    from motorlab.pipeline.engine.graph import resolve_function
    from motorlab.pipeline.engine.instantiate import instantiate

    fn = resolve_function(run, run)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        kwargs = {k: instantiate(v) for k, v in params.items()}
        kwargs.update(fixed)
        kwargs[shard_kw] = chunk
        out = fn(**kwargs)
    if not isinstance(out, dict) or not all(isinstance(v, np.ndarray) for v in out.values()):
        raise TypeError(f"{run}: a sharded stage must return a dict of arrays")
    return out, [_portable(w) for w in caught]


def _portable(w: warnings.WarningMessage) -> tuple:
    """A warning as a tuple that survives pickling (a category defined where the parent cannot
    import it becomes a UserWarning naming it)."""
    import pickle

    category, message = w.category, str(w.message)
    try:
        pickle.loads(pickle.dumps(category))
    except Exception:
        category, message = UserWarning, f"{w.category.__name__}: {message}"
    return category, message, w.filename, w.lineno


def reissue(caught: list[tuple]) -> None:
    """Issue the warnings a worker recorded (:func:`run_chunk`) in this process."""
    for category, message, filename, lineno in caught:
        warnings.warn_explicit(message, category, filename, lineno)


PR_SET_PDEATHSIG = 1
WATCH_S = 0.5   # how often the watchdog looks at the parent


def _set_pdeathsig(sig: int = signal.SIGKILL) -> bool:
    """Ask Linux to send ``sig`` to this process when its parent thread exits."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def watch_parent(parent_pid: int) -> None:
    """Exit this process as soon as ``parent_pid`` is no longer its parent (the parent died and
    the process was re-parented). Call first thing in a worker process."""
    # PDEATHSIG fires when the *thread* that forked us exits; the pool's workers are started by
    # the parent's main thread (ProcessPoolExecutor.submit), which outlives the pool.
    _set_pdeathsig(signal.SIGKILL)
    if os.getppid() != parent_pid:       # the parent died before prctl took effect
        os._exit(1)

    def watchdog() -> None:
        while True:
            time.sleep(WATCH_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watchdog, name="motorlab-parent-watch", daemon=True).start()


class LocalExecutor:
    def __init__(self, workers: int = 2):
        self.workers = max(1, int(workers))

    def map(self, fn: Callable[..., dict], jobs: list[tuple[int, tuple]]) -> Iterator[tuple[int, dict]]:
        if self.workers == 1 or len(jobs) <= 1:
            for i, args in jobs:
                yield i, fn(*args)
            return
        ctx = mp.get_context("spawn")
        pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                      initializer=watch_parent, initargs=(os.getpid(),))
        try:
            futs = {pool.submit(fn, *args): i for i, args in jobs}
            for f in cf.as_completed(futs):
                yield futs[f], f.result()
        except BaseException:
            _terminate(pool)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


def _terminate(pool: cf.ProcessPoolExecutor) -> None:
    """Stop a pool's workers now (their chunks are lost; nothing of theirs was committed)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.terminate()
        except (OSError, ValueError, AttributeError):
            pass
    for p in procs:
        try:
            p.join(5)
            if p.is_alive():
                p.kill()
        except (OSError, ValueError, AttributeError, AssertionError):
            pass


class RayExecutor:
    def __init__(self, address: str | None = None, num_cpus: int | None = None):
        self.address, self.num_cpus = address, num_cpus

    def map(self, fn: Callable[..., dict], jobs: list[tuple[int, tuple]]) -> Iterator[tuple[int, dict]]:
        try:
            import ray
        except ImportError:
            raise RuntimeError("executor=ray needs Ray: pip install 'motorlab[ray]'") from None
        if not ray.is_initialized():
            kw: dict[str, Any] = {"ignore_reinit_error": True, "log_to_driver": False,
                                  "runtime_env": {"env_vars": {"PYTHONPATH": os.environ.get("PYTHONPATH", "")}}}
            if self.address:
                kw["address"] = self.address
            elif self.num_cpus:
                kw["num_cpus"] = self.num_cpus
            ray.init(**kw)
        remote = ray.remote(num_cpus=1)(fn)
        refs = {remote.remote(*args): i for i, args in jobs}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for r in done:
                yield refs[r], ray.get(r)


def make_executor(cfg: dict[str, Any] | None):
    cfg = dict(cfg or {})
    kind = cfg.pop("kind", "local")
    if kind == "local":
        return LocalExecutor(workers=cfg.get("workers", 2))
    if kind == "ray":
        return RayExecutor(address=cfg.get("address"), num_cpus=cfg.get("num_cpus"))
    raise ValueError(f"executor.kind: {kind!r} is not one of ['local', 'ray']")

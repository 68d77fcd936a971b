"""Independent stages at the same time: a pool of worker processes kept for a run.

``executor.stages`` (conf/executor/local.yaml; ``auto`` = the CPUs this process may use, at most
:data:`MAX_AUTO`; ``1`` = one stage after another in the run's own process, as before) says how
many stages may compute at once. It is execution-only: it is never part of a key, and a stage
computes the same bits wherever it runs.

Who does what:

* The **main process** (:class:`~motorlab.pipeline.engine.engine.Engine`) keeps the plan, the
  keys, the leases, the progress and cache log lines and the timing records. It hands a worker a
  ready stage (every input committed to the store) as plain data — the stage's node (function
  path, raw config, input names), the keys of its inputs, its ``SeedSequence`` and the manifest
  it will commit.
* A **worker** (:func:`_worker`) opens the same store, loads the inputs by key, instantiates the
  config, calls the stage function with the same keyword arguments as the sequential path (same
  ``rng``, same ``progress``), encodes the result and commits it (the store is multi-process
  safe: atomic commits, first complete writer wins). It sends back its timings and the warnings
  the stage raised, which the main process counts in the stage's one line
  (:class:`~motorlab.pipeline.engine.progress.StageWarnings`) as if the stage had run there.
  Its log records (progress lines included) are forwarded to the main process, which handles
  them with its own handlers (console, Hydra's job log), in the order the worker logged them.
* A **sharded** stage is prepared and merged in the main process (as in a sequential run: chunk
  keys, cached chunks, chunk commits, the chunk progress bar); its chunks are tasks of the same
  pool, so the pool's size bounds everything that computes at once (no pool inside a pool).

Workers are spawned (a fresh interpreter: the same environment, so the same BLAS/OpenMP thread
defaults as the sequential path, which runs in a fresh interpreter too), ignore SIGINT (the main
process stops them), and die with the main process however it dies (``watch_parent``: Linux's
``PR_SET_PDEATHSIG`` plus a watchdog thread).
"""
from __future__ import annotations

import logging
import multiprocessing as mp
import os
import pickle
import signal
import sys
import threading
import time
import traceback
import warnings
from contextlib import contextmanager
from multiprocessing.connection import Connection, wait
from typing import Any, Callable, Iterator

log = logging.getLogger("motorlab")

#: ``executor.stages: auto`` starts workers only when at least this many distinct stages are to be
#: computed: a pool's start-up (fresh interpreters importing NumPy, scikit-learn, MuJoCo: ~3 s
#: measured on the 2-core machine, `experiment=toy` 4.0 s one at a time vs 7.5 s with two
#: workers) is paid back only by a run with many stages (the thesis quick: 201, 178 s → 101 s).
#: An explicit number always uses workers.
AUTO_MIN_STAGES = 16
#: ``executor.stages: auto`` uses at most this many worker processes
MAX_AUTO = 4


def stage_count(cfg: dict[str, Any] | None) -> int:
    """How many stages may compute at once for an executor config (``None``: 1, the sequential
    path of programmatic use; a local executor without ``stages``: ``auto``). Raises
    ConfigError for a bad value."""
    from motorlab.pipeline.core.errors import ConfigError

    if cfg is None:
        return 1
    if cfg.get("kind", "local") != "local":
        return 1   # the Ray executor runs stages one after another (its chunks run as Ray tasks)
    v = cfg.get("stages", "auto")
    if v == "auto":
        if mp.current_process().daemon:   # a daemonic process may not start workers
            return 1
        return max(1, min(MAX_AUTO, _cpus()))
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ConfigError(f"executor.stages: expected a positive integer or auto, got {v!r}")
    return v


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:   # not on Linux
        return os.cpu_count() or 1


def count_execution(name: str, key: str) -> None:
    """Execution counter for tests: one line per executed stage in $MOTORLAB_COUNTER_DIR."""
    d = os.environ.get("MOTORLAB_COUNTER_DIR")
    if not d:
        return
    line = f"{name}\t{key}\t{os.getpid()}\n".encode()
    fd = os.open(os.path.join(d, "executions.log"), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        os.write(fd, line)
    finally:
        os.close(fd)


class InputUnavailable(Exception):
    """A worker could not load an input of its stage (vanished, corrupt): the main process then
    runs the stage itself, which recomputes or quarantines as a sequential run does."""


class RemoteError(Exception):
    """An exception from a worker that could not be sent as itself (its class is renamed to the
    original's name, so ``StageFailed``'s one line reads the same)."""


def _portable_exc(e: BaseException) -> tuple[Any, str, str]:
    tb = "".join(traceback.format_exception(type(e), e, e.__traceback__))
    try:
        data = pickle.dumps(e)
        pickle.loads(data)
        return data, type(e).__name__, tb
    except Exception:
        return None, f"{type(e).__name__}: {e}", tb


def rebuild_exc(data: Any, text: str, tb: str, pid: int = 0) -> BaseException:
    """The exception a worker sent (:func:`_portable_exc`), its traceback as a note."""
    if data is not None:
        try:
            e = pickle.loads(data)
        except Exception:
            e = None
        if isinstance(e, BaseException):
            e.add_note(f"(raised in stage worker process {pid}:)\n{tb.rstrip()}")
            return e
        text = f"{type(e).__name__}: {e}"
    name, _, msg = text.partition(": ")
    cls = type(name or "RemoteError", (RemoteError,), {})
    err = cls(msg)
    err.add_note(f"(raised in stage worker process {pid}:)\n{tb.rstrip()}")
    return err


# -- the worker side -------------------------------------------------------------------------------
class _Forward(logging.Handler):
    """Sends a worker's log records to the main process (the message formatted here)."""

    def __init__(self, conn: Connection):
        super().__init__()
        self.conn = conn
        self._send = threading.Lock()   # a record and a result never interleave on the pipe

    def emit(self, record: logging.LogRecord) -> None:
        try:
            d = dict(record.__dict__)
            d["msg"], d["args"] = record.getMessage(), None
            if record.exc_info:
                d["exc_text"] = record.exc_text or logging.Formatter().formatException(record.exc_info)
            d["exc_info"] = None
            d.pop("message", None)
            with self._send:
                self.conn.send(("log", d))
        except Exception:
            pass

    def send(self, msg: Any) -> None:
        with self._send:
            self.conn.send(msg)


def _worker(ppid: int, conn: Connection, levels: dict[str, int]) -> None:
    from motorlab.pipeline.engine.executors import watch_parent

    watch_parent(ppid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C: the main process stops the pool
    root = logging.getLogger()
    for h in list(root.handlers):
        root.removeHandler(h)
    fwd = _Forward(conn)
    root.addHandler(fwd)
    for name, level in levels.items():
        (logging.getLogger(name) if name else root).setLevel(level)
    stores: dict[tuple, Any] = {}
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        tid, kind, payload = task
        try:
            out = _stage_task(payload, stores) if kind == "stage" else _chunk_task(payload, stores)
            msg: tuple = ("done", tid, out)
            try:
                fwd.send(msg)
                continue
            except Exception as e:   # a result that cannot be sent (unpicklable)
                msg = ("error", tid, {"exc": _portable_exc(e), "warnings": [], "pid": os.getpid()})
        except BaseException as e:
            msg = ("error", tid, {"exc": _portable_exc(e), "warnings": list(getattr(e, "_caught", [])),
                                  "pid": os.getpid()})
        try:
            fwd.send(msg)
        except Exception:
            return


def _open_store(spec: tuple, stores: dict[tuple, Any]) -> Any:
    from motorlab.pipeline.store.store import Store

    if spec not in stores:
        root, strict, readonly, ttl = spec
        stores[spec] = Store(root, strict=strict, readonly=readonly, lease_ttl=ttl)
    return stores[spec]


def _stage_task(p: dict[str, Any], stores: dict[tuple, Any]) -> dict[str, Any]:
    """Load inputs, run, encode, commit one stage (the sequential path's ``Engine.stage_kwargs`` and
    ``Engine.execute``, in a worker)."""
    import numpy as np

    from motorlab.pipeline.engine.executors import _portable
    from motorlab.pipeline.engine.progress import tqdm_progress
    from motorlab.pipeline.store.layout import CorruptEntry, StoreError
    from motorlab.pipeline.store.serialize import encode

    store = _open_store(p["store"], stores)
    node = p["node"]
    inst: Callable[[Any], Any] | None = p["instantiate"]
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as early:
        warnings.simplefilter("always")
        kwargs: dict[str, Any] = {}
        for kw, v in node.params.items():
            kwargs[kw] = inst(v) if inst is not None else v
        loaded: dict[str, Any] = {}
        for kw, ups in node.inputs.items():
            vals = []
            for u in ups:
                if u not in loaded:
                    try:
                        loaded[u] = store.load(p["input_keys"][u])
                    except (KeyError, CorruptEntry) as e:
                        raise InputUnavailable(f"{u}: {type(e).__name__}: {e}") from None
                vals.append(loaded[u])
            kwargs[kw] = vals if kw in node.gathered else vals[0]
        if node.labels is not None and "labels" in node.param_names:
            kwargs["labels"] = node.labels
        if node.uses_rng:
            kwargs["rng"] = np.random.default_rng(p["seed"])
        if node.uses_progress:
            kwargs["progress"] = tqdm_progress(node.name)
        fn = node.func
    t1 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            value = fn(**kwargs)
            kind, parts = encode(value, allow_nonfinite=node.allow_nonfinite)
        except BaseException as e:
            e._caught = [_portable(w) for w in caught]  # type: ignore[attr-defined]
            raise
    t2 = time.perf_counter()
    del value, kwargs, loaded
    count_execution(node.name, p["key"])
    out: dict[str, Any] = {"inputs_s": t1 - t0, "compute_s": t2 - t1, "pid": os.getpid(),
                           "early": [_portable(w) for w in early], "warnings": [_portable(w) for w in caught]}
    meta = dict(p["meta"], created=time.time(), timings={"inputs_s": t1 - t0, "compute_s": t2 - t1})
    try:
        store.commit(p["key"], kind, parts, meta)   # (this store has no remote: the main process pushes)
    except StoreError as e:
        out.update(commit_error=str(e), kind=kind, parts=[(q.name, q.format, q.data) for q in parts])
    return out


def _chunk_task(p: tuple, stores: dict[tuple, Any]) -> Any:
    from motorlab.pipeline.engine.executors import run_chunk

    return run_chunk(*p)


# -- the main-process side -------------------------------------------------------------------------
@contextmanager
def _main_not_reimported(keep: bool) -> Iterator[None]:
    """Spawn a worker without re-importing this process's ``__main__`` there (multiprocessing's
    default: for ``motorlab``, the whole CLI and Hydra, ~1 s per worker): the worker's code is
    in this module. Kept (``keep``) when a stage function is defined in ``__main__``."""
    main = sys.modules.get("__main__")
    if keep or main is None:
        yield
        return
    saved: dict[str, Any] = {k: main.__dict__[k] for k in ("__spec__", "__file__") if k in main.__dict__}
    try:
        main.__spec__ = None
        main.__dict__.pop("__file__", None)
        yield
    finally:
        main.__dict__.update(saved)
        if "__spec__" not in saved:
            main.__dict__.pop("__spec__", None)


class StagePool:
    """Up to ``n`` spawned worker processes (started when first needed), each with its own pipe
    (tasks in; log records and results out, in the order the worker sent them). :meth:`poll`
    returns what arrived; a worker that died is reported as ``("died", tid, exitcode)`` for the
    task it held."""

    def __init__(self, n: int, keep_main: bool = False):
        self.n = max(1, int(n))
        self.keep_main = keep_main   # a stage function lives in __main__: workers import it
        self._ctx = mp.get_context("spawn")
        self._levels = {"": logging.getLogger().level}
        for name, lg in logging.root.manager.loggerDict.items():
            if isinstance(lg, logging.Logger) and lg.level != logging.NOTSET:
                self._levels[name] = lg.level
        self.procs: list[Any] = []
        self.conns: list[Connection] = []
        self.busy: dict[int, int] = {}       # worker index -> task id
        self.dead: set[int] = set()

    def _spawn(self) -> int:
        here, there = self._ctx.Pipe(duplex=True)
        p = self._ctx.Process(target=_worker, args=(os.getpid(), there, self._levels), daemon=False,
                              name="motorlab-stage-worker")
        with _main_not_reimported(self.keep_main):
            p.start()
        there.close()
        self.procs.append(p)
        self.conns.append(here)
        return len(self.procs) - 1

    def free(self) -> int | None:
        """An idle worker (one is started if all are busy and fewer than ``n`` live), or None."""
        for i in range(len(self.procs)):
            if i not in self.busy and i not in self.dead:
                return i
        if len(self.procs) - len(self.dead) < self.n:
            return self._spawn()
        return None

    @property
    def running(self) -> int:
        return len(self.busy)

    def submit(self, worker: int, tid: int, kind: str, payload: Any) -> None:
        self.busy[worker] = tid
        self.conns[worker].send((tid, kind, payload))

    def poll(self, timeout: float) -> list[tuple]:
        """Messages from the workers: ``("log", record dict)``, ``("done", tid, result)``,
        ``("error", tid, info)``, ``("died", tid, exitcode)``."""
        live = [i for i in range(len(self.procs)) if i not in self.dead]
        if not live:
            time.sleep(min(timeout, 0.05))
            return []
        wait([self.conns[i] for i in live] + [self.procs[i].sentinel for i in live], timeout)
        out: list[tuple] = []
        for i in live:
            conn = self.conns[i]
            try:
                while conn.poll():
                    msg = conn.recv()
                    if msg[0] in ("done", "error"):
                        self.busy.pop(i, None)
                    out.append(msg)
            except (EOFError, OSError):
                pass
            if not self.procs[i].is_alive():
                self.dead.add(i)
                tid = self.busy.pop(i, None)
                if tid is not None:
                    out.append(("died", tid, self.procs[i].exitcode))
        return out

    def close(self, *, kill: bool = False) -> None:
        """Stop the workers: politely (a ``None`` task: they finish nothing more) or, with
        ``kill``, at once (SIGTERM, then SIGKILL for any still alive after 5 s)."""
        for i, c in enumerate(self.conns):
            if not kill and i not in self.dead:
                try:
                    c.send(None)
                except (OSError, ValueError):
                    pass
        if kill:
            for p in self.procs:
                try:
                    p.terminate()
                except (OSError, ValueError, AttributeError):
                    pass
        deadline = time.monotonic() + 5.0
        for p in self.procs:
            try:
                p.join(max(0.0, deadline - time.monotonic()))
                if p.is_alive():
                    p.kill()
                    p.join(5)
            except (OSError, ValueError, AttributeError, AssertionError):
                pass
        for c in self.conns:
            try:
                c.close()
            except OSError:
                pass


def handle_record(d: dict[str, Any]) -> None:
    """Handle a worker's log record with this process's handlers."""
    rec = logging.makeLogRecord(d)
    logging.getLogger(rec.name if rec.name != "root" else None).handle(rec)

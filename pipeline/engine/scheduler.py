"""The concurrent path of :meth:`Engine.run <motorlab.pipeline.engine.engine.Engine.run>`
(``executor.stages`` > 1): independent stages computed at the same time by the worker pool of
:mod:`motorlab.pipeline.engine.concurrent`, while this process keeps the plan, the leases, the log
and progress lines and the timing records.

:func:`run_concurrent` is the loop; :class:`ConcurrentRun` its state — what is pending, in flight,
waiting for another job's lease, done (by key), failed — and the rules for starting a stage or a
chunk of a sharded one and for taking in what a worker sends back.
"""
from __future__ import annotations

import logging
import time
import warnings
from typing import Any

from motorlab.pipeline.engine.concurrent import StagePool, handle_record
from motorlab.pipeline.engine.progress import RunProgress, StageWarnings
from motorlab.pipeline.engine.stage import StageFailed, stage_seed
from motorlab.pipeline.store.serialize import decode, encode

log = logging.getLogger("motorlab")


def run_concurrent(engine: Any, todo: list[str], progress: RunProgress, workers: int) -> None:
    """Compute ``todo`` (in topological order) with up to ``workers`` stages at once in worker
    processes; the plan, leases, log lines and timing records stay in this process."""
    rank = engine.chain_rank(todo, progress)
    pending = dispatch_order(engine, todo, rank)
    in_main = any(engine.graph.nodes[n].func_path.startswith("__main__.") for n in todo)
    run = ConcurrentRun(engine, progress, pending, StagePool(workers, keep_main=in_main))
    log.info("computing %d stage(s), up to %d at once (executor.stages=%s)", len(todo), workers,
             (engine.executor_cfg or {}).get("stages", "auto"))
    try:
        while run.unfinished():
            run.resolve_followers()
            if not run.failed:
                run.dispatch()
            for msg in run.pool.poll(0.2 if run.waiting else 2.0):
                if msg[0] == "log":
                    handle_record(msg[1])
                else:
                    run.finished(msg)
            run.check_waiting()
            run.check_stuck()
        if run.failed:
            raise run.failed[0]
        run.pool.close()
    except BaseException:
        run.pool.close(kill=True)
        raise
    finally:
        run.release_all()


def dispatch_order(engine: Any, todo: list[str], rank: dict[str, float]) -> list[str]:
    """The order pending stages are tried in: a stage's ``priority`` (pipeline YAML; higher
    first), then the longest chain of work from it to the end of the run (recorded compute
    times, 1 s for a stage never timed — so in a cold store a long chain of short stages would
    otherwise go before a short chain of long ones), then the plan's topological order."""
    order = {n: i for i, n in enumerate(todo)}
    return sorted(todo, key=lambda n: (-engine.graph.nodes[n].priority, -rank[n], order[n]))


#: the warnings registry of stage arguments built in workers ("default" filters: once per place)
_EARLY_WARNINGS: dict[Any, Any] = {}


class ConcurrentRun:
    """The state of one concurrent :meth:`Engine.run`: what is pending, in flight, waiting for
    another job's lease, done (by key), failed."""

    def __init__(self, engine: Any, progress: RunProgress, pending: list[str], pool: Any):
        self.e, self.progress, self.pending, self.pool = engine, progress, pending, pool
        self.done: set[str] = set()               # keys committed (or held in memory) in this run
        self.mem_only: set[str] = set()           # keys whose result could not be committed
        self.owner: dict[str, str] = {}           # key -> the stage computing it now
        self.leases: dict[str, Any] = {}          # key -> the lease held for it
        self.waiting: dict[str, float] = {}       # stage -> when to look at the other job's lease again
        self.tasks: dict[int, tuple[str, str, Any]] = {}   # task id -> (kind, stage, chunk index)
        self.shards: dict[str, dict[str, Any]] = {}        # sharded stage -> its state
        self.chunk_queue: list[tuple[str, int, tuple]] = []
        self.failed: list[StageFailed] = []
        self._tid = 0
        self._todo_set = set(pending)

    # -- bookkeeping ---------------------------------------------------------------------------
    def unfinished(self) -> bool:
        if self.failed:
            return bool(self.tasks)   # after a failure: wait for what runs, start nothing
        return bool(self.pending or self.tasks or self.waiting or self.shards)

    def ready(self, name: str) -> bool:
        node = self.e.graph.nodes[name]
        return all(u not in self._todo_set or self.e.key(u) in self.done
                   for ups in node.inputs.values() for u in ups)

    def release(self, key: str) -> None:
        lease = self.leases.pop(key, None)
        if lease is not None:
            lease.release()

    def release_all(self) -> None:
        for key in list(self.leases):
            self.release(key)
        for st in self.shards.values():
            try:
                st["bar_cm"].__exit__(None, None, None)
            except Exception:
                pass

    def _key_done(self, key: str) -> None:
        self.done.add(key)
        self.owner.pop(key, None)
        self.release(key)

    def resolve_followers(self) -> None:
        """Stages whose key another stage of this run has computed: cached, as in a sequential run."""
        for name in [n for n in self.pending if self.e.key(n) in self.done]:
            key = self.e.key(name)
            self.pending.remove(name)
            self.progress.start(name, remaining=self._remaining() + [name])
            if key in self.e.computed_keys:
                log.info("%s: cached %s (computed earlier in this run by %s)", name, key[:12],
                         self.e.computed_keys[key])
            else:
                log.info("%s: cached %s (committed by another job)", name, key[:12])
            if key in self.mem_only:
                self.e.values[name] = self.e.values[self.e.computed_keys[key]]

    def _remaining(self) -> list[str]:
        busy = [n for kind, n, _ in self.tasks.values() if kind == "stage"]
        return list(dict.fromkeys(busy + list(self.shards) + self.pending))

    # -- starting work -------------------------------------------------------------------------
    def dispatch(self) -> None:
        """Start what can start: chunks of sharded stages already started first, then pending
        stages whose inputs are done, longest chain first, while workers are free."""
        while not self.failed:
            while self.chunk_queue:
                w = self.pool.free()
                if w is None:
                    return
                name, i, job = self.chunk_queue.pop(0)
                self._submit(w, "chunk", name, i, job)
            if not self._start_one():
                return

    def _start_one(self) -> bool:
        """Start (or settle) one pending stage; False when none can start now."""
        for name in list(self.pending):
            if name in self.waiting or not self.ready(name):
                continue
            key = self.e.key(name)
            if key in self.owner:       # another stage of this run computes the same key
                continue
            node = self.e.graph.nodes[name]
            inline = any(self.e.key(u) in self.mem_only for ups in node.inputs.values() for u in ups)
            if node.shard is None and not inline and self.pool.free() is None:
                return False
            if not self._take(name, key):
                return True
            self.pending.remove(name)
            self.progress.start(name, remaining=self._remaining() + [name])
            self.owner[key] = name
            if inline:        # an input only this process holds (its commit failed): run it here
                try:
                    self.e.values[name] = self.e.execute(name)
                except StageFailed as err:
                    self._fail(name, err)
                    return False
                self._after_inline(name, key)
            elif node.shard is not None:
                self._start_sharded(name)
            else:
                self._start_stage(name, key)
            return True
        return False

    def _take(self, name: str, key: str) -> bool:
        """The lease for ``key`` (False: another job computes it, or it is committed already)."""
        lease = self.e.store.acquire(key)
        if lease is None:
            log.info("%s: another job is computing %s; waiting", name, key[:12])
            self.waiting[name] = time.monotonic() + 0.2
            return False
        if self.e.is_cached(key, name):   # committed while we waited
            lease.release()
            self._cached_by_another_job(name, key)
            return False
        self.leases[key] = lease
        return True

    def _cached_by_another_job(self, name: str, key: str) -> None:
        self.pending.remove(name)
        self.progress.start(name, remaining=self._remaining() + [name])
        log.info("%s: cached %s (committed by another job)", name, key[:12])
        self.done.add(key)

    def _submit(self, worker: int, kind: str, name: str, index: Any, payload: Any) -> None:
        self._tid += 1
        self.tasks[self._tid] = (kind, name, index)
        self.pool.submit(worker, self._tid, kind, payload)

    def _start_stage(self, name: str, key: str) -> None:
        e = self.e
        node = e.graph.nodes[name]
        st = e.store
        payload = {
            "store": (str(st.root), st.strict, st._readonly_mode, st.lease_ttl),
            "node": node, "key": key, "instantiate": e.instantiate,
            "input_keys": {u: e.key(u) for ups in node.inputs.values() for u in ups},
            "seed": stage_seed(e.seed, node.base) if node.uses_rng else None,
            "meta": e.stage_meta(name, 0.0, 0.0),
        }
        w = self.pool.free()
        assert w is not None
        log.info("%s: running (key %s)", name, key[:12])
        self._submit(w, "stage", name, None, payload)

    def _start_sharded(self, name: str) -> None:
        """A sharded stage: its inputs loaded and its chunks prepared here, its chunks computed by
        the pool, merged and committed here (as in a sequential run)."""
        e = self.e
        node = e.graph.nodes[name]
        key = e.key(name)
        t0 = time.perf_counter()
        try:
            kwargs = e.stage_kwargs(node)
        except Exception as err:
            self._fail(name, err if isinstance(err, StageFailed) else StageFailed(name, err))
            return
        t1 = time.perf_counter()
        log.info("%s: running (key %s)", name, key[:12])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                st = e.shard_begin(node, kwargs)
            except Exception as err:
                self._fail(name, StageFailed(name, err))
                return
        from motorlab.pipeline.engine.executors import _portable

        st.update(t0=t0, t1=t1, caught=[_portable(w) for w in caught], left=len(st["jobs"]))
        self.shards[name] = st
        for i, job in st["jobs"]:
            self.chunk_queue.append((name, i, job))
        if not st["jobs"]:
            self._finish_sharded(name)

    def _finish_sharded(self, name: str) -> None:
        from motorlab.pipeline.engine.executors import reissue

        e = self.e
        node = e.graph.nodes[name]
        st = self.shards.pop(name)
        st["bar_cm"].__exit__(None, None, None)
        try:
            with StageWarnings(name):
                reissue(st["caught"])
                value, chunk_keys = e.shard_merge(st)
            kind, parts = encode(value, allow_nonfinite=node.allow_nonfinite)
            t2 = time.perf_counter()
            e.values[name] = e.commit_result(name, kind, parts, st["t1"] - st["t0"], t2 - st["t1"], chunk_keys)
        except Exception as err:
            self._fail(name, err if isinstance(err, StageFailed) else StageFailed(name, err))
            return
        self._after_inline(name, e.key(name))

    def _after_inline(self, name: str, key: str) -> None:
        """A result computed in this process: committed, or (commit failed) held in memory."""
        if not self.e.is_cached(key, name):
            self.mem_only.add(key)
        self._key_done(key)

    def _fail(self, name: str, err: StageFailed) -> None:
        key = self.e.key(name)
        self.owner.pop(key, None)
        self.release(key)
        if self.tasks:
            log.info("%s failed; waiting for %d running task(s) to finish", name, len(self.tasks))
        self.failed.append(err)

    # -- results -------------------------------------------------------------------------------
    def finished(self, msg: tuple) -> None:
        from motorlab.pipeline.engine.concurrent import InputUnavailable, rebuild_exc
        from motorlab.pipeline.engine.executors import reissue

        what, tid, info = msg
        kind, name, index = self.tasks.pop(tid)
        e = self.e
        if kind == "chunk":
            self._chunk_finished(name, index, what, info)
            return
        key = e.key(name)
        if what == "died":
            self._fail(name, StageFailed(name, RuntimeError(
                f"its worker process died (exit code {info}); nothing of it was committed")))
            return
        if what == "error":
            data, text, tb = info["exc"]
            err = rebuild_exc(data, text, tb, info.get("pid", 0))
            with StageWarnings(name):
                reissue(info["warnings"])
            if isinstance(err, InputUnavailable):   # a vanished or bad input: this process recomputes it
                log.warning("%s: %s; running it here", name, err)
                try:
                    e.values[name] = e.execute(name)
                except StageFailed as sf:
                    self._fail(name, sf)
                    return
                self._after_inline(name, key)
                return
            self._fail(name, StageFailed(name, err))
            return
        for category, message, filename, lineno in info["early"]:   # (building its arguments: not counted,
            warnings.warn_explicit(message, category, filename, lineno,   # shown as they would be here)
                                   registry=_EARLY_WARNINGS)
        with StageWarnings(name):   # counted in one line; the full text goes to the job log
            reissue(info["warnings"])
        e.executed.append(name)
        e.computed_keys[key] = name
        if "commit_error" in info:
            from motorlab.pipeline.store.store import StoreError

            if e.store._readonly_mode == "fail":
                self._fail(name, StageFailed(name, StoreError(info["commit_error"])))
                return
            log.error("%s: %s", name, info["commit_error"])
            e.values[name] = decode(info["kind"], info["parts"])
            self.mem_only.add(key)
        elif e.store.remote is not None:
            e.store.remote.send(e.store, [key])
        e.record_computed(name, info["compute_s"])
        self._key_done(key)

    def _chunk_finished(self, name: str, i: int, what: str, info: Any) -> None:
        from motorlab.pipeline.engine.concurrent import rebuild_exc

        st = self.shards.get(name)
        if st is None:   # its stage failed already
            return
        if what != "done":
            if what == "died":
                err: BaseException = RuntimeError(f"its worker process died (exit code {info})")
            else:
                data, text, tb = info["exc"]
                err = rebuild_exc(data, text, tb, info.get("pid", 0))
            self._drop_shard(name)
            self._fail(name, StageFailed(name, err))
            return
        value, caught = info
        st["caught"].extend(caught)
        try:
            self.e.shard_chunk_done(self.e.graph.nodes[name], st, i, value)
        except Exception as err:
            self._drop_shard(name)
            self._fail(name, StageFailed(name, err))
            return
        st["left"] -= 1
        if st["left"] == 0:
            self._finish_sharded(name)

    def _drop_shard(self, name: str) -> None:
        """A sharded stage that failed: its progress bar closed, its queued chunks not started."""
        st = self.shards.pop(name)
        st["bar_cm"].__exit__(None, None, None)
        self.chunk_queue = [c for c in self.chunk_queue if c[0] != name]

    # -- another job's leases --------------------------------------------------------------------
    def check_waiting(self) -> None:
        now = time.monotonic()
        for name, when in list(self.waiting.items()):
            if when > now:
                continue
            key = self.e.key(name)
            if self.e.is_cached(key, name):
                del self.waiting[name]
                self._cached_by_another_job(name, key)
            elif not self.e.store.lease_holder_alive(key):
                del self.waiting[name]     # the holder died: dispatch takes the lease now
            else:
                self.waiting[name] = now + 0.2

    def check_stuck(self) -> None:
        if self.failed or self.tasks or self.waiting or self.shards or self.chunk_queue or not self.pending:
            return
        if any(self.ready(n) for n in self.pending):
            return
        raise RuntimeError(f"scheduler: nothing runs and none of {len(self.pending)} pending stage(s) is "
                           f"ready (first: {self.pending[0]})")

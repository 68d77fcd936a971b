"""Keys, plans and execution of a stage graph against a store."""
from __future__ import annotations

import hashlib
import logging
import socket
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from motorlab.pipeline.core import canonical
from motorlab.pipeline.engine.concurrent import count_execution, stage_count
from motorlab.pipeline.engine.execution_only import keyed
from motorlab.pipeline.engine.fingerprint import code_fingerprint, file_hashes, library_versions
from motorlab.pipeline.engine.graph import Graph, Node
from motorlab.pipeline.engine.progress import (  # noqa: F401 (re-exported)
    LineProgress,
    RunProgress,
    StageWarnings,
    progress_mode,
    timing_record,
    tqdm_progress,
)
from motorlab.pipeline.store.serialize import decode, encode
from motorlab.pipeline.store.store import CorruptEntry, Store, StoreError

log = logging.getLogger("motorlab")


class StageFailed(RuntimeError):
    def __init__(self, stage: str, err: BaseException):
        super().__init__(f"stage {stage} failed: {type(err).__name__}: {err}")
        self.stage, self.err = stage, err


@dataclass
class PlanItem:
    stage: str
    key: str
    status: str      # "cached" | "run"
    reason: str
    components: dict[str, Any]

    def as_json(self) -> dict[str, Any]:
        return {"stage": self.stage, "key": self.key, "status": self.status, "reason": self.reason}


def _targets_in(v: Any) -> list[str]:
    out: list[str] = []
    if isinstance(v, dict):
        t = v.get("_target_")
        if isinstance(t, str):
            out.append(t.rpartition(".")[0] or t)
            out.append(t)
        for x in v.values():
            out.extend(_targets_in(x))
    elif isinstance(v, list):
        for x in v:
            out.extend(_targets_in(x))
    return out


def _diff(a: Any, b: Any, path: str) -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += _diff(a.get(k), b.get(k), f"{path}.{k}" if path else k)
        return out
    return [] if a == b else [path]


def explain(new: dict[str, Any], old: dict[str, Any] | None) -> str:
    """Why a key differs from the last one committed for the stage (e.g. 'config learner.k')."""
    if old is None:
        return "new"
    reasons: list[str] = []
    if new.get("version") != old.get("version") or new.get("run") != old.get("run"):
        reasons.append("version")
    reasons += [f"config {p}" for p in _diff(new.get("config"), old.get("config"), "")]
    reasons += [f"input {p}" for p in _diff(new.get("inputs"), old.get("inputs"), "")]
    reasons += [f"code {p}" for p in _diff(new.get("code"), old.get("code"), "")]
    reasons += [f"file {p}" for p in _diff(new.get("files"), old.get("files"), "")]
    reasons += [f"library {p}" for p in _diff(new.get("libs"), old.get("libs"), "")]
    if new.get("seed") != old.get("seed"):
        reasons.append("seed")
    if new.get("salt") != old.get("salt"):
        reasons.append("cache_salt")
    if not reasons:
        return "entry missing or invalid"
    if len(reasons) > 4:
        reasons = reasons[:4] + [f"+{len(reasons) - 4} more"]
    return "; ".join(reasons)


def stage_seed(root_seed: int, base: str) -> np.random.SeedSequence:
    h = int(hashlib.sha256(base.encode()).hexdigest()[:16], 16)
    return np.random.SeedSequence([int(root_seed), h])


def _count(node: Node, key: str) -> None:
    """Execution counter for tests: one line per executed stage in $MOTORLAB_COUNTER_DIR."""
    count_execution(node.name, key)


class Engine:
    """Computes keys for a graph, decides what is cached, runs the rest, commits results."""

    def __init__(self, graph: Graph, store: Store, *, seed: int = 0, cache_salt: str = "",
                 instantiate=None, executor: dict[str, Any] | None = None, scope: str = "",
                 scale: str = ""):
        self.executor_cfg = executor
        #: stages computed at once (executor.stages; execution-only, never in a key)
        self.stages = stage_count(executor)
        self.scale = str(scale or "")   # the run's scale name: the ETA of a stage never run here
        self.scope = scope   # the experiment: plan reasons compare with its own last run
        self.graph, self.store, self.seed, self.salt = graph, store, int(seed), str(cache_salt)
        self._instantiate = instantiate
        self._keys: dict[str, str] = {}
        self._components: dict[str, dict[str, Any]] = {}
        self.values: dict[str, Any] = {}
        self.timings: dict[str, dict[str, Any]] = {}
        self.executed: list[str] = []
        self.computed_keys: dict[str, str] = {}   # key -> the stage of this run that computed it

    # -- keys --------------------------------------------------------------------------------------
    def components(self, name: str) -> dict[str, Any]:
        if name in self._components:
            return self._components[name]
        node = self.graph.nodes[name]
        modules = [node.run.rpartition(".")[0]] + _targets_in(node.params)
        comp = {
            "stage": node.base,
            "label": node.label,
            "version": node.version,
            "run": node.run,
            # execution-only parameters (threads, n_jobs) are not part of the key
            "config": canonical.canonical(keyed(node.params), f"stage {node.base}"),
            "inputs": {kw: [self.key(u) for u in ups] if kw in node.gathered else self.key(ups[0])
                       for kw, ups in sorted(node.inputs.items())},
            "code": code_fingerprint(modules),
            "files": file_hashes(node.params),
            "libs": library_versions(modules),   # the distributions this stage reaches
            "seed": self.seed if node.uses_rng else None,
            "salt": self.salt,
        }
        if node.labels is not None:
            comp["labels"] = node.labels
        self._components[name] = comp
        return comp

    def render_key(self) -> str:
        """The store key of the report stage's rendering (pipeline.report_files)."""
        report = self.graph.report
        assert report is not None, "render_key: this pipeline has no report stage"
        return canonical.digest({"render_of": self.key(report), "name": self.scope or "run", "v": 1})

    def key(self, name: str) -> str:
        if name not in self._keys:
            self._keys[name] = canonical.digest(self.components(name))
        return self._keys[name]

    def _bad_entry(self, key: str, name: str, e: CorruptEntry) -> None:
        """A cached entry failed a check: quarantine it, loudly (strict mode: fail)."""
        if self.store.strict:
            raise e
        if self.store.writable:
            self.store.quarantine(key, e.reason)
        log.warning("%s: cached entry %s is bad (%s); recomputing", name, key[:12], e.reason)

    def _cached(self, key: str, name: str) -> bool:
        try:
            return self.store.has(key)
        except CorruptEntry as e:
            self._bad_entry(key, name, e)
            return False

    def plan(self, targets: list[str]) -> list[PlanItem]:
        items = []
        for name in self.graph.needed(targets):
            key = self.key(name)
            comp = self.components(name)
            if self._cached(key, name):
                items.append(PlanItem(name, key, "cached", "cached", comp))
            else:
                prev = (self.store.latest(f"{self.scope}/{name}") if self.scope else None) or self.store.latest(name)
                reason = explain(comp, prev.get("components") if prev and prev.get("key") != key else None) \
                    if prev else "new"
                items.append(PlanItem(name, key, "run", reason, comp))
        return items

    def previous_compute_s(self, name: str) -> float | None:
        """The compute time recorded when this stage was last committed (for the ETA)."""
        try:
            prev = (self.store.latest(f"{self.scope}/{name}") if self.scope else None) or self.store.latest(name)
            m = self.store.manifest(prev["key"]) if prev and prev.get("key") else None
            t = ((m or {}).get("timings") or {}).get("compute_s")
            if isinstance(t, (int, float)):
                return float(t)
            return timing_record(self.store, self.graph.nodes[name].run, self.scale)
        except Exception:
            return None

    # -- execution -----------------------------------------------------------------------------------
    def load(self, name: str) -> Any:
        """A stage's value: from memory, the store, or computed (a bad or vanished entry)."""
        return self._load(name)

    def _load(self, name: str) -> Any:
        if name in self.values:
            return self.values[name]
        key = self.key(name)
        try:
            v = self.store.load(key)
        except CorruptEntry as e:
            self._bad_entry(key, name, e)
            v = self._execute(name)
        except KeyError:
            log.warning("%s: entry %s vanished (garbage-collected?); recomputing", name, key[:12])
            v = self._execute(name)
        self.values[name] = v
        return v

    def _kwargs(self, node: Node) -> dict[str, Any]:
        kwargs: dict[str, Any] = {}
        for kw, v in node.params.items():
            kwargs[kw] = self._instantiate(v) if self._instantiate is not None else v
        for kw, ups in node.inputs.items():
            vals = [self._load(u) for u in ups]
            kwargs[kw] = vals if kw in node.gathered else vals[0]
        if node.labels is not None and "labels" in node.param_names:
            kwargs["labels"] = node.labels
        if node.uses_rng:
            kwargs["rng"] = np.random.default_rng(stage_seed(self.seed, node.base))
        if node.uses_progress:
            kwargs["progress"] = tqdm_progress(node.name)
        return kwargs

    def _execute(self, name: str) -> Any:
        node = self.graph.nodes[name]
        key = self.key(name)
        t0 = time.perf_counter()
        try:
            kwargs = self._kwargs(node)
        except StageFailed:
            raise
        except Exception as e:
            raise StageFailed(name, e) from e
        t1 = time.perf_counter()
        log.info("%s: running (key %s)", name, key[:12])
        chunk_keys: list[str] = []
        try:
            with StageWarnings(name):   # counted in one line; the full text goes to the job log
                if node.shard is not None:
                    value, chunk_keys = self._run_sharded(node, kwargs)
                else:
                    value = node.func(**kwargs)
            kind, parts = encode(value, allow_nonfinite=node.allow_nonfinite)
        except Exception as e:
            raise StageFailed(name, e) from e
        t2 = time.perf_counter()
        return self._commit_result(name, kind, parts, t1 - t0, t2 - t1, chunk_keys)

    def _meta(self, name: str, inputs_s: float, compute_s: float) -> dict[str, Any]:
        return {"stage": name, "index_as": f"{self.scope}/{name}" if self.scope else name,
                "components": self.components(name), "host": socket.gethostname(),
                "created": time.time(), "timings": {"inputs_s": inputs_s, "compute_s": compute_s},
                "libs": library_versions()}

    def _commit_result(self, name: str, kind: str, parts: list, inputs_s: float, compute_s: float,
                       chunk_keys: list[str]) -> Any:
        """Count, commit (or say why not), time and log a result computed in this process."""
        node = self.graph.nodes[name]
        key = self.key(name)
        _count(node, key)
        self.executed.append(name)
        self.computed_keys[key] = name
        value = decode(kind, [(p.name, p.format, p.data) for p in parts])
        meta = self._meta(name, inputs_s, compute_s)
        if chunk_keys:
            meta["chunks"] = chunk_keys
        if self.store.writable:
            try:
                self.store.commit(key, kind, parts, meta)
            except StoreError as e:
                if self.store._readonly_mode == "fail":
                    raise StageFailed(name, e) from e
                log.error("%s: %s", name, e)
        else:
            if self.store._readonly_mode == "fail":
                raise StageFailed(name, StoreError(f"store {self.store.root} is read-only and "
                                                   f"{name} is not cached"))
            log.warning("%s: store %s is read-only; result not cached", name, self.store.root)
        self._computed(name, compute_s)
        return value

    def _computed(self, name: str, compute_s: float) -> None:
        self.timings[name] = {"compute_s": compute_s, "cached": False}
        if self.store.writable:
            timing_record(self.store, self.graph.nodes[name].run, self.scale, compute_s)
        log.info("%s: computed here in %.2f s (key %s)", name, compute_s, self.key(name)[:12])

    # -- sharding --------------------------------------------------------------------------------
    def chunk_keys(self, name: str, arr: np.ndarray) -> list[tuple[slice, str]]:
        node = self.graph.nodes[name]
        assert node.shard is not None
        comp = dict(self.components(name))
        comp["inputs"] = {k: v for k, v in comp["inputs"].items() if k != node.shard["input"]}
        size = int(node.shard["size"])
        out = []
        for i in range(0, len(arr), size):
            rows = np.ascontiguousarray(arr[i:i + size])
            rd = hashlib.sha256(rows.tobytes()).hexdigest()
            out.append((slice(i, i + size), canonical.digest({"chunk_of": comp, "rows": rd,
                                                             "shape": list(rows.shape), "dtype": str(rows.dtype)})))
        return out

    def _run_sharded(self, node: Node, kwargs: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
        from motorlab.pipeline.engine.executors import make_executor, reissue, run_chunk

        st = self._shard_begin(node, kwargs)
        executor = make_executor(self.executor_cfg)
        try:
            for i, (value, caught) in executor.map(run_chunk, st["jobs"]):
                reissue(caught)   # counted by the stage's StageWarnings like its own
                self._shard_chunk_done(node, st, i, value)
        finally:
            st["bar_cm"].__exit__(None, None, None)
        return self._shard_merge(st)

    def _shard_begin(self, node: Node, kwargs: dict[str, Any]) -> dict[str, Any]:
        """A sharded stage's chunk keys, its cached chunks loaded, the jobs of the others (each
        ``(index, run_chunk's arguments)``), its chunk progress bar opened."""
        kw = node.shard["input"]  # type: ignore[index]
        arr = np.asarray(kwargs[kw])
        chunks = self.chunk_keys(node.name, arr)
        results: dict[int, dict[str, Any]] = {}
        todo = []
        cache = getattr(self.store, "remote", None)
        if cache is not None and cache.pull_on:   # chunks another job pushed
            missing = []
            for _, ck in chunks:
                try:
                    if not self.store.has(ck):
                        missing.append(ck)
                except CorruptEntry:
                    missing.append(ck)
            cache.fetch(self.store, missing)
        for i, (sl, ck) in enumerate(chunks):
            try:
                if self.store.has(ck):
                    results[i] = self.store.load(ck)
                    continue
            except CorruptEntry as e:
                self._bad_entry(ck, f"{node.name} chunk {i}", e)
            todo.append(i)
        log.info("%s: %d chunk(s), %d cached, %d to compute", node.name, len(chunks), len(chunks) - len(todo), len(todo))
        fixed = {k: v for k, v in kwargs.items() if k in node.inputs and k != kw}
        jobs = [(i, (node.run, node.params, fixed, kw, arr[chunks[i][0]])) for i in todo]
        bar_cm = tqdm_progress(node.name)(total=len(arr), desc="chunks")
        bar = bar_cm.__enter__()
        bar.update(sum(len(arr[chunks[i][0]]) for i in results))
        return {"arr": arr, "chunks": chunks, "results": results, "jobs": jobs, "bar": bar,
                "bar_cm": bar_cm}

    def _shard_chunk_done(self, node: Node, st: dict[str, Any], i: int, value: Any) -> None:
        """Commit one computed chunk and keep its decoded value."""
        chunks, arr = st["chunks"], st["arr"]
        kind, parts = encode(value, allow_nonfinite=node.allow_nonfinite)
        ck = chunks[i][1]
        meta = {"stage": f"{node.name}#chunk", "components": {"chunk_of": node.name, "index": i},
                "host": socket.gethostname(), "created": time.time(), "libs": library_versions()}
        if self.store.writable:
            try:
                self.store.commit(ck, kind, parts, meta)
            except StoreError as e:
                log.error("%s: chunk %d not cached: %s", node.name, i, e)
        _count(Node(name=f"{node.name}#chunk{i}", base=node.base, run=node.run,
                    func_path=node.func_path, params={}, inputs={}), ck)
        st["results"][i] = decode(kind, [(p.name, p.format, p.data) for p in parts])
        st["bar"].update(len(arr[chunks[i][0]]))

    @staticmethod
    def _shard_merge(st: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
        results, chunks = st["results"], st["chunks"]
        names = list(results[0]) if results else []
        merged = {k: np.concatenate([results[i][k] for i in range(len(chunks))]) for k in names}
        return merged, [ck for _, ck in chunks]

    def _wait_or_compute(self, name: str) -> Any:
        key = self.key(name)
        while True:
            lease = self.store.acquire(key)
            if lease is not None:
                with lease:
                    if self._cached(key, name):   # committed while we waited, or earlier in this run
                        if key in self.computed_keys:
                            log.info("%s: cached %s (computed earlier in this run by %s)", name, key[:12],
                                     self.computed_keys[key])
                        else:
                            log.info("%s: cached %s (committed by another job)", name, key[:12])
                        return self._load(name)
                    return self._execute(name)
            log.info("%s: another job is computing %s; waiting", name, key[:12])
            while self.store.lease_holder_alive(key) and not self._cached(key, name):
                time.sleep(0.2)
            if self._cached(key, name):
                log.info("%s: cached %s (committed by another job)", name, key[:12])
                return self._load(name)

    def run(self, targets: list[str], load: bool = True) -> dict[str, Any]:
        self.store.clean_tmp()
        needed = self.graph.needed(targets)
        # Decide hits first: only stages that must run (and their missing inputs) are computed.
        status = {n: self._cached(self.key(n), n) for n in needed}
        cache = getattr(self.store, "remote", None)
        if cache is not None and cache.pull_on and not all(status.values()):
            # a missing stage is looked up on the remote before it is computed
            want = [self.key(n) for n in needed if not status[n]]
            if self.graph.report in needed and not status[self.graph.report]:
                want.append(self.render_key())
            if cache.fetch(self.store, want):
                status = {n: status[n] or self._cached(self.key(n), n) for n in needed}
        for name in needed:
            if status[name]:
                log.info("%s: cached %s", name, self.key(name)[:12])
                self.timings[name] = {"compute_s": 0.0, "cached": True}
        progress = RunProgress(self, needed, status)
        todo = [n for n in needed if not status[n]]
        workers = self._stage_workers(todo)
        if workers > 1:
            progress.parallel = workers
            self._run_concurrent(todo, progress, workers)
        else:
            for name in todo:
                progress.start(name)
                self.values[name] = self._wait_or_compute(name)
        out: dict[str, Any] = {}
        if not load:
            return out
        for t in needed:
            if t in targets or self.graph.nodes[t].base in targets:
                out[t] = self._load(t)
        return out


    # -- independent stages at the same time (executor.stages; pipeline/engine/concurrent.py) ----------
    def _stage_workers(self, todo: list[str]) -> int:
        """How many stage workers this run uses: 1 (the sequential path) unless ``executor.stages``
        allows more, at least two distinct keys are to be computed, results can be committed
        (workers hand results over through the store: a read-only store runs sequentially) and
        the stages' plain data can be sent to a worker."""
        if self.stages <= 1 or len(todo) < 2:
            return 1
        import multiprocessing as mp

        if mp.current_process().daemon:   # a daemonic process may not start workers
            return 1
        if mp.get_start_method(allow_none=True) not in (None, "spawn", "fork", "forkserver"):
            # a job of a parallel sweep launcher (joblib's loky workers): the sweep's jobs are the
            # parallelism, and a spawned worker could not start under loky's start method
            log.debug("stages run one after another in a %s worker", mp.get_start_method(allow_none=True))
            return 1
        distinct = len({self.key(n) for n in todo})
        if distinct < 2 or not self.store.writable:
            return 1
        from motorlab.pipeline.engine.concurrent import AUTO_MIN_STAGES

        if (self.executor_cfg or {}).get("stages", "auto") == "auto" and distinct < AUTO_MIN_STAGES:
            return 1   # a small run: the workers' start-up would cost more than they save
        try:
            import pickle

            pickle.dumps((self._instantiate, [self.graph.nodes[n] for n in todo]))
        except Exception as e:   # e.g. a lambda as instantiate: run here
            log.debug("stages run one after another: %s", e)
            return 1
        return min(self.stages, distinct)

    def _rank(self, todo: list[str], progress: RunProgress) -> dict[str, float]:
        """The longest chain of work from each stage to the end of the run (recorded compute
        times, 1 s for a stage never timed): stages on long chains start first."""
        users: dict[str, list[str]] = {n: [] for n in todo}
        for n in todo:
            for ups in self.graph.nodes[n].inputs.values():
                for u in ups:
                    if u in users and n not in users[u]:
                        users[u].append(n)
        rank: dict[str, float] = {}
        for n in reversed(todo):   # todo is in topological order
            own = progress.prior.get(n)
            rank[n] = (own if own is not None else 1.0) + max((rank[u] for u in users[n]), default=0.0)
        return rank

    def _run_concurrent(self, todo: list[str], progress: RunProgress, workers: int) -> None:
        """Compute ``todo`` (in topological order) with up to ``workers`` stages at once in worker
        processes; the plan, leases, log lines and timing records stay in this process."""
        from motorlab.pipeline.engine.concurrent import StagePool, handle_record

        order = {n: i for i, n in enumerate(todo)}
        rank = self._rank(todo, progress)
        pending = sorted(todo, key=lambda n: (-rank[n], order[n]))
        in_main = any(self.graph.nodes[n].func_path.startswith("__main__.") for n in todo)
        run = _ConcurrentRun(self, progress, pending, StagePool(workers, keep_main=in_main))
        log.info("computing %d stage(s), up to %d at once (executor.stages=%s)", len(todo), workers,
                 (self.executor_cfg or {}).get("stages", "auto"))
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


#: the warnings registry of stage arguments built in workers ("default" filters: once per place)
_EARLY_WARNINGS: dict[Any, Any] = {}


class _ConcurrentRun:
    """The state of one concurrent :meth:`Engine.run`: what is pending, in flight, waiting for
    another job's lease, done (by key), failed."""

    def __init__(self, engine: Engine, progress: RunProgress, pending: list[str], pool: Any):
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
                    self.e.values[name] = self.e._execute(name)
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
        if self.e._cached(key, name):   # committed while we waited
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
            "node": node, "key": key, "instantiate": e._instantiate,
            "input_keys": {u: e.key(u) for ups in node.inputs.values() for u in ups},
            "seed": stage_seed(e.seed, node.base) if node.uses_rng else None,
            "meta": e._meta(name, 0.0, 0.0),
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
            kwargs = e._kwargs(node)
        except Exception as err:
            self._fail(name, err if isinstance(err, StageFailed) else StageFailed(name, err))
            return
        t1 = time.perf_counter()
        log.info("%s: running (key %s)", name, key[:12])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                st = e._shard_begin(node, kwargs)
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
                value, chunk_keys = e._shard_merge(st)
            kind, parts = encode(value, allow_nonfinite=node.allow_nonfinite)
            t2 = time.perf_counter()
            e.values[name] = e._commit_result(name, kind, parts, st["t1"] - st["t0"], t2 - st["t1"], chunk_keys)
        except Exception as err:
            self._fail(name, err if isinstance(err, StageFailed) else StageFailed(name, err))
            return
        self._after_inline(name, e.key(name))

    def _after_inline(self, name: str, key: str) -> None:
        """A result computed in this process: committed, or (commit failed) held in memory."""
        if not self.e._cached(key, name):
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
                    e.values[name] = e._execute(name)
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
        e._computed(name, info["compute_s"])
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
            self.e._shard_chunk_done(self.e.graph.nodes[name], st, i, value)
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
            if self.e._cached(key, name):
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

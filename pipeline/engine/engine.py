"""Keys, plans and execution of a stage graph against a store."""
from __future__ import annotations

import hashlib
import logging
import socket
import time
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
from motorlab.pipeline.engine.stage import StageFailed, stage_seed  # noqa: F401 (re-exported)
from motorlab.pipeline.store.serialize import decode, encode
from motorlab.pipeline.store.store import CorruptEntry, Store, StoreError

log = logging.getLogger("motorlab")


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


def _count(node: Node, key: str) -> None:
    """Execution counter for tests: one line per executed stage in $MOTORLAB_COUNTER_DIR."""
    count_execution(node.name, key)


class Engine:
    """Computes keys for a graph, decides what is cached, runs the rest, commits results.

    The steps of running one stage — ``is_cached``, ``stage_kwargs``, ``execute``,
    ``stage_meta``, ``commit_result``, ``record_computed``, ``shard_begin`` /
    ``shard_chunk_done`` / ``shard_merge``, ``chain_rank`` — are public: the sequential path
    below and the concurrent one (:mod:`motorlab.pipeline.engine.scheduler`) compose them."""

    def __init__(self, graph: Graph, store: Store, *, seed: int = 0, cache_salt: str = "",
                 instantiate=None, executor: dict[str, Any] | None = None, scope: str = "",
                 scale: str = ""):
        self.executor_cfg = executor
        #: stages computed at once (executor.stages; execution-only, never in a key)
        self.stages = stage_count(executor)
        self.scale = str(scale or "")   # the run's scale name: the ETA of a stage never run here
        self.scope = scope   # the experiment: plan reasons compare with its own last run
        self.graph, self.store, self.seed, self.salt = graph, store, int(seed), str(cache_salt)
        self.instantiate = instantiate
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

    def is_cached(self, key: str, name: str) -> bool:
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
            if self.is_cached(key, name):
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
            v = self.execute(name)
        except KeyError:
            log.warning("%s: entry %s vanished (garbage-collected?); recomputing", name, key[:12])
            v = self.execute(name)
        self.values[name] = v
        return v

    def stage_kwargs(self, node: Node) -> dict[str, Any]:
        kwargs: dict[str, Any] = {}
        for kw, v in node.params.items():
            kwargs[kw] = self.instantiate(v) if self.instantiate is not None else v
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

    def execute(self, name: str) -> Any:
        node = self.graph.nodes[name]
        key = self.key(name)
        t0 = time.perf_counter()
        try:
            kwargs = self.stage_kwargs(node)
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
        return self.commit_result(name, kind, parts, t1 - t0, t2 - t1, chunk_keys)

    def stage_meta(self, name: str, inputs_s: float, compute_s: float) -> dict[str, Any]:
        return {"stage": name, "index_as": f"{self.scope}/{name}" if self.scope else name,
                "components": self.components(name), "host": socket.gethostname(),
                "created": time.time(), "timings": {"inputs_s": inputs_s, "compute_s": compute_s},
                "libs": library_versions()}

    def commit_result(self, name: str, kind: str, parts: list, inputs_s: float, compute_s: float,
                       chunk_keys: list[str]) -> Any:
        """Count, commit (or say why not), time and log a result computed in this process."""
        node = self.graph.nodes[name]
        key = self.key(name)
        _count(node, key)
        self.executed.append(name)
        self.computed_keys[key] = name
        value = decode(kind, [(p.name, p.format, p.data) for p in parts])
        meta = self.stage_meta(name, inputs_s, compute_s)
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
        self.record_computed(name, compute_s)
        return value

    def record_computed(self, name: str, compute_s: float) -> None:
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

        st = self.shard_begin(node, kwargs)
        executor = make_executor(self.executor_cfg)
        try:
            for i, (value, caught) in executor.map(run_chunk, st["jobs"]):
                reissue(caught)   # counted by the stage's StageWarnings like its own
                self.shard_chunk_done(node, st, i, value)
        finally:
            st["bar_cm"].__exit__(None, None, None)
        return self.shard_merge(st)

    def shard_begin(self, node: Node, kwargs: dict[str, Any]) -> dict[str, Any]:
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

    def shard_chunk_done(self, node: Node, st: dict[str, Any], i: int, value: Any) -> None:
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
    def shard_merge(st: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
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
                    if self.is_cached(key, name):   # committed while we waited, or earlier in this run
                        if key in self.computed_keys:
                            log.info("%s: cached %s (computed earlier in this run by %s)", name, key[:12],
                                     self.computed_keys[key])
                        else:
                            log.info("%s: cached %s (committed by another job)", name, key[:12])
                        return self._load(name)
                    return self.execute(name)
            log.info("%s: another job is computing %s; waiting", name, key[:12])
            while self.store.lease_holder_alive(key) and not self.is_cached(key, name):
                time.sleep(0.2)
            if self.is_cached(key, name):
                log.info("%s: cached %s (committed by another job)", name, key[:12])
                return self._load(name)

    def run(self, targets: list[str], load: bool = True) -> dict[str, Any]:
        self.store.clean_tmp()
        needed = self.graph.needed(targets)
        # Decide hits first: only stages that must run (and their missing inputs) are computed.
        status = {n: self.is_cached(self.key(n), n) for n in needed}
        cache = getattr(self.store, "remote", None)
        if cache is not None and cache.pull_on and not all(status.values()):
            # a missing stage is looked up on the remote before it is computed
            want = [self.key(n) for n in needed if not status[n]]
            if self.graph.report in needed and not status[self.graph.report]:
                want.append(self.render_key())
            if cache.fetch(self.store, want):
                status = {n: status[n] or self.is_cached(self.key(n), n) for n in needed}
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

            pickle.dumps((self.instantiate, [self.graph.nodes[n] for n in todo]))
        except Exception as e:   # e.g. a lambda as instantiate: run here
            log.debug("stages run one after another: %s", e)
            return 1
        return min(self.stages, distinct)

    def chain_rank(self, todo: list[str], progress: RunProgress) -> dict[str, float]:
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
        processes (:func:`motorlab.pipeline.engine.scheduler.run_concurrent`)."""
        from motorlab.pipeline.engine.scheduler import run_concurrent

        run_concurrent(self, todo, progress, workers)

"""Executors for sharded stages: chunks of a large input computed in parallel.

``local`` runs chunks in worker processes (``workers: 1`` runs them in-process); ``ray`` runs them
as Ray tasks (a local Ray instance, or a cluster with ``address``). Workers get the stage's plain
config and instantiate it themselves, so nothing unpicklable crosses a process boundary; the
parent commits each chunk to the store as it completes, so a crash loses at most the chunks in
flight.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
from typing import Any, Callable, Iterator

import numpy as np


def run_chunk(run: str, params: dict[str, Any], fixed: dict[str, Any], shard_kw: str,
              chunk: np.ndarray) -> dict[str, Any]:
    """Executed in a worker: instantiate the stage's config, call the function on one chunk."""
    from pipeline.instantiate import instantiate
    from pipeline.graph import resolve_function

    fn = resolve_function(run, run)
    kwargs = {k: instantiate(v) for k, v in params.items()}
    kwargs.update(fixed)
    kwargs[shard_kw] = chunk
    out = fn(**kwargs)
    if not isinstance(out, dict) or not all(isinstance(v, np.ndarray) for v in out.values()):
        raise TypeError(f"{run}: a sharded stage must return a dict of arrays")
    return out


class LocalExecutor:
    def __init__(self, workers: int = 2):
        self.workers = max(1, int(workers))

    def map(self, fn: Callable[..., dict], jobs: list[tuple[int, tuple]]) -> Iterator[tuple[int, dict]]:
        if self.workers == 1 or len(jobs) <= 1:
            for i, args in jobs:
                yield i, fn(*args)
            return
        ctx = mp.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx) as pool:
            futs = {pool.submit(fn, *args): i for i, args in jobs}
            try:
                for f in cf.as_completed(futs):
                    yield futs[f], f.result()
            except BaseException:
                for f in futs:
                    f.cancel()
                raise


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

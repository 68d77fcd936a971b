"""Stage functions for tests/engine/test_concurrent.py: independent branches, an rng, a gather,
progress, a warning, a failure, and stages that record when they ran.

``MOTORLAB_TEST_STAMPS`` (a directory; not part of any key): ``meet`` writes ``<tag>.start``,
then waits (at most 60 s) until every tag of ``others`` has started, and records what it saw in
``<tag>.json`` — two ``meet`` stages that overlap in time see each other start."""
from __future__ import annotations

import json
import os
import time
import warnings

import numpy as np


def source(n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.standard_normal((n, 3))


def transform(x: np.ndarray, scale: float, rng: np.random.Generator) -> dict[str, np.ndarray]:
    from sklearn.exceptions import ConvergenceWarning

    warnings.warn("transform did not converge", ConvergenceWarning)
    return {"y": np.asarray(x) @ np.full((3, 3), scale) + rng.standard_normal((len(x), 3)) * 1e-3}


def counted(x: np.ndarray, progress) -> dict[str, float]:
    import logging

    logging.getLogger("motorlab").info("counted: hello from process %d", os.getpid())
    with progress(total=len(x), desc="rows") as bar:
        s = 0.0
        for row in np.asarray(x):
            s += float(np.sum(row ** 2))
            bar.update(1)
    return {"s": s}


def meet(x: np.ndarray, tag: str, others: list[str]) -> dict[str, float]:
    d = os.environ.get("MOTORLAB_TEST_STAMPS")
    if d:
        t0 = time.time()
        with open(os.path.join(d, f"{tag}.start"), "w") as f:
            f.write(repr(t0))
        seen = {}
        while time.time() - t0 < 60 and len(seen) < len(others):
            for o in others:
                p = os.path.join(d, f"{o}.start")
                if o not in seen and os.path.exists(p):
                    seen[o] = float(open(p).read() or "nan")
            time.sleep(0.02)
        with open(os.path.join(d, f"{tag}.json"), "w") as f:
            json.dump({"start": t0, "end": time.time(), "pid": os.getpid(), "saw": seen}, f)
    return {"sum": float(np.sum(np.asarray(x)))}


def combine(parts: list, labels=None) -> dict[str, float]:
    return {f"p{i}": float(np.sum(np.asarray(p["y"] if isinstance(p, dict) else p))) for i, p in enumerate(parts)}


def total(a, b, c, d) -> dict[str, float]:
    return {"a": float(np.sum(a["sum"])), "b": float(np.sum(b["sum"])), "c": float(c["s"]),
            "d": float(np.sum(d["x"]))}


def boom(x: np.ndarray) -> dict[str, float]:
    warnings.warn("about to fail", UserWarning)
    raise ValueError("boom in a worker")


def doubled(design: np.ndarray) -> dict[str, np.ndarray]:
    return {"x": np.asarray(design) * 2.0}

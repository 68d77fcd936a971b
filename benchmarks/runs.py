"""Benchmark (issue 16): `motorlab runs` over a store with 1,000 recorded runs, and
`motorlab compare --experiment toy --last 100`, each as seconds beyond start-up (`motorlab help`,
the same interpreter and imports) and as a ratio to it.

    python benchmarks/runs.py [--n 1000]      # writes benchmarks/results/runs.json

Budgets: runs ≤ 0.5 s beyond start-up, compare --last 100 ≤ 1 s beyond start-up.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def make_store(root: Path, n: int) -> None:
    """``n`` job records shaped like run_job's (20 store keys, 6 metrics), a tenth of them sweep jobs."""
    (root / "runs").mkdir(parents=True)
    t0 = time.time() - n * 60
    for i in range(n):
        sweep = f"sweep{i // 10}" if i % 10 < 3 and i > 100 else None
        rec = {"experiment": "toy", "overrides": ["experiment=toy", f"learner.n_neighbors={1 + i % 7}",
                                                 f"seed={i % 3}", "scale.n_test=10"],
               "run_dir": f"/x/outputs/2026-01-01/{i:05d}", "host": "h", "pid": i, "started": t0 + 60 * i,
               "job": i % 10, "sweep": sweep, "keys": {f"stage{j}": uuid.uuid4().hex * 2 for j in range(20)},
               "executed": [f"stage{j}" for j in range(5)], "wall_s": 1.0 + i % 5,
               "status": "ok" if i % 13 else "failed",
               "metrics": {"error_cm": 0.1 + i % 11 / 100, "max_error_cm": 0.3, "unconverged": 0,
                           "query_s": 0.001, "fit_s": 0.2, "n_test": 10}}
        (root / "runs" / f"20260101-{uuid.uuid4().hex[:12]}.json").write_text(json.dumps(rec, indent=1))
        if sweep:
            d = root / "sweeps" / sweep
            d.mkdir(parents=True, exist_ok=True)
            (d / f"{i % 10:05d}.json").write_text(json.dumps(rec, indent=1))


def best(cmd: list[str], env: dict, cwd: Path, repeat: int = 5) -> float:
    b = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, env=env, cwd=cwd, check=True, capture_output=True)
        b = min(b, time.perf_counter() - t)
    return b


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1000)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "store"
        make_store(store, a.n)
        env = dict(os.environ, MOTORLAB_STORE=str(store), MOTORLAB_PROGRESS="0",
                   PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        py = [sys.executable, "-m", "motorlab.pipeline"]
        startup = best(py + ["help"], env, ROOT)
        runs = best(py + ["runs"], env, ROOT)
        comp = best(py + ["compare", "--experiment", "toy", "--last", "100"], env, ROOT)
    res = {"records": a.n, "startup_s": startup, "runs_s": runs, "compare_last100_s": comp,
           "runs_beyond_startup_s": runs - startup, "compare_beyond_startup_s": comp - startup,
           "runs_ratio": runs / startup, "compare_ratio": comp / startup,
           "runs_ok": runs - startup <= 0.5, "compare_ok": comp - startup <= 1.0}
    out = ROOT / "benchmarks" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "runs.json").write_text(json.dumps(res, indent=1))
    for k, v in res.items():
        print(f"{k:28s} {v:.3f}" if isinstance(v, float) else f"{k:28s} {v}")
    return 0 if res["runs_ok"] and res["compare_ok"] else 1


if __name__ == "__main__":
    sys.exit(main())

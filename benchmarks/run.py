"""Benchmarks: every number is a ratio against a reference measured in the same run.

    python benchmarks/run.py                 # all quick benchmarks
    python benchmarks/run.py cached_rerun store_io
    python benchmarks/run.py --list

Results are printed as a table and written to benchmarks/results/<name>.json.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
BENCHES: dict[str, Callable[[], dict[str, Any]]] = {}


def bench(fn):
    BENCHES[fn.__name__] = fn
    return fn


def _timeit(cmd: list[str], env: dict[str, str], cwd: Path, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, env=env, cwd=cwd, check=True, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    return best


def _env(store: Path) -> dict[str, str]:
    env = dict(os.environ, MOTORLAB_STORE=str(store), MOTORLAB_PROGRESS="0",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return env


@bench
def cached_rerun() -> dict[str, Any]:
    """A fully cached rerun of a 10-stage toy pipeline vs bare `python -c 'import motorlab.pipeline'`."""
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        env = _env(d / "store")
        run = [sys.executable, "-m", "motorlab.pipeline", "run", "experiment=bench10"]
        subprocess.run(run, env=env, cwd=d, check=True, capture_output=True)
        plan = subprocess.run([sys.executable, "-m", "motorlab.pipeline", "plan", "--json", "experiment=bench10"],
                              env=env, cwd=d, check=True, capture_output=True, text=True)
        stages = json.loads(plan.stdout)["stages"]
        assert all(s["status"] == "cached" for s in stages), stages
        base = _timeit([sys.executable, "-c", "import motorlab.pipeline"], env, d, repeat=5)
        cached = _timeit(run, env, d, repeat=3)
    over = cached - base
    return {"stages": len(stages), "startup_s": base, "cached_run_s": cached, "overhead_s": over,
            "target": "overhead <= 1.5 s", "ok": over <= 1.5}


@bench
def compose_thesis() -> dict[str, Any]:
    """`motorlab run --cfg job experiment=thesis` (compose the whole thesis config, run nothing)
    vs bare `python -c 'import motorlab.pipeline'`; the same interpreter, best of 5."""
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        env = _env(d / "store")
        base = _timeit([sys.executable, "-c", "import motorlab.pipeline"], env, d, repeat=5)
        cmd = [sys.executable, "-m", "motorlab.pipeline", "run", "--cfg", "job", "experiment=thesis"]
        out = subprocess.run(cmd, env=env, cwd=d, check=True, capture_output=True, text=True).stdout
        assert "name: thesis" in out, out[:500]
        assert not (d / "outputs").exists() and not (d / "store").exists()
        cfg = _timeit(cmd, env, d, repeat=5)
    over = cfg - base
    return {"startup_s": base, "cfg_job_s": cfg, "ratio": cfg / base, "overhead_s": over,
            "target": "overhead <= 1.5 s", "ok": over <= 1.5}


@bench
def store_io() -> dict[str, Any]:
    """Store write+read (fsync, digest, verification included) of a 100 MB array vs np.save/np.load."""
    from motorlab.pipeline.store.serialize import encode
    from motorlab.pipeline.store.store import Store

    a = np.random.default_rng(0).random(100 * 2**20 // 8)
    with tempfile.TemporaryDirectory(dir=ROOT) as d:
        d = Path(d)
        ref, ref_sync, ours, full = [], [], [], []
        for r in range(3):
            t0 = time.perf_counter()
            np.save(d / f"plain{r}.npy", a)
            b = np.load(d / f"plain{r}.npy")
            ref.append(time.perf_counter() - t0)
            assert b.shape == a.shape
            # the same with the durability the store pays for (fsync before reading back)
            t0 = time.perf_counter()
            with open(d / f"sync{r}.npy", "wb") as f:
                np.save(f, a)
                f.flush()
                os.fsync(f.fileno())
            b = np.load(d / f"sync{r}.npy")
            ref_sync.append(time.perf_counter() - t0)
            store = Store(d / f"store{r}")
            key = f"{r:064x}"
            t0 = time.perf_counter()
            kind, parts = encode({"a": a})
            store.commit(key, kind, parts, {"stage": "bench"})
            v = Store(d / f"store{r}").load(key)
            ours.append(time.perf_counter() - t0)
            assert np.array_equal(v["a"], a)
            t0 = time.perf_counter()
            v = Store(d / f"store{r}").load(key, full_verify=True)
            full.append(time.perf_counter() - t0)
    ratio = min(ref) / min(ours)
    return {"numpy_s": min(ref), "numpy_fsync_s": min(ref_sync), "store_s": min(ours),
            "throughput_ratio": ratio, "throughput_ratio_vs_fsync": min(ref_sync) / min(ours),
            "full_digest_read_s": min(full),
            "note": "store write = encode + sha256 + write + fsync + rename; read = manifest, size, "
                    "magic and the writer's digest stamp (full_digest_read_s: sha256 re-check as verify does)",
            "target": "ratio >= 0.5", "ok": ratio >= 0.5}


# -- a cached rerun against DVC's no-op -------------------------------------------------------
#: bench10's 13 stages and their inputs (conf/experiment/bench10.yaml, pipeline reaching_sweep)
BENCH10_DAG = {
    "train_design": [], "design_range": ["train_design"], "train_data": ["design_range"],
    "diagnose": ["train_data"], "test_targets": [],
    **{f"predictor_k{k}": ["train_data"] for k in (1, 3, 5)},
    **{f"reaching_k{k}": [f"predictor_k{k}", "test_targets"] for k in (1, 3, 5)},
    "figures": [f"reaching_k{k}" for k in (1, 3, 5)],
    "report": [f"reaching_k{k}" for k in (1, 3, 5)] + ["figures", "diagnose"],
}


def _dvc() -> str | None:
    import shutil

    return os.environ.get("DVC") or shutil.which("dvc") or (
        str(Path(sys.executable).with_name("dvc")) if Path(sys.executable).with_name("dvc").exists() else None)


def _dvc_project(d: Path, dvc: str) -> None:
    """bench10's stage graph as a DVC pipeline: one ``dvc.yaml`` stage per Motorlab stage, each
    a Python step that reads its inputs' outputs and writes its own (a small array file)."""
    d.mkdir(parents=True)
    (d / "step.py").write_text(
        "import hashlib, sys\nfrom pathlib import Path\n"
        "h = hashlib.sha256(sys.argv[1].encode())\n"
        "for f in sys.argv[3:]:\n    h.update(Path(f).read_bytes())\n"
        "Path(sys.argv[2]).write_bytes(h.digest() * 4096)\n")
    lines = ["stages:"]
    for name, ups in BENCH10_DAG.items():
        deps = ["step.py"] + [f"out/{u}.bin" for u in ups]
        lines += [f"  {name}:",
                  f"    cmd: {sys.executable} step.py {name} out/{name}.bin " + " ".join(f"out/{u}.bin" for u in ups),
                  "    deps:"] + [f"      - {x}" for x in deps] + ["    outs:", f"      - out/{name}.bin"]
    (d / "dvc.yaml").write_text("\n".join(lines) + "\n")
    (d / "out").mkdir()
    subprocess.run([dvc, "init", "--no-scm", "-q"], cwd=d, check=True, capture_output=True)
    subprocess.run([dvc, "config", "core.analytics", "false"], cwd=d, check=True, capture_output=True)
    subprocess.run([dvc, "repro", "-q"], cwd=d, check=True, capture_output=True)


def _load() -> str:
    try:
        return " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "?"


@bench
def cached_vs_dvc() -> dict[str, Any]:
    """A fully cached bench10 rerun vs DVC's no-op `dvc repro` (and plan vs `dvc status`), interleaved."""
    dvc = _dvc()
    if dvc is None:
        return {"skipped": "dvc not installed (pip install dvc, or DVC=/path/to/dvc)", "ok": True}
    reps = int(os.environ.get("BENCH_REPEAT", "7"))
    from tests.helpers import compile_checkout

    compile_checkout()   # as pip byte-compiles DVC's modules at install (PYTHONDONTWRITEBYTECODE here)
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        env = _env(d / "store")
        env["MOTORLAB_CACHE"] = str(d / "cache")
        ours = {"run": [sys.executable, "-m", "motorlab.pipeline", "run", "experiment=bench10"],
                "plan": [sys.executable, "-m", "motorlab.pipeline", "plan", "experiment=bench10"]}
        theirs = {"run": [dvc, "repro"], "plan": [dvc, "status"]}
        subprocess.run(ours["run"], env=env, cwd=d, check=True, capture_output=True)
        _dvc_project(d / "dvc", dvc)
        time.sleep(2.5)   # files written above settle (the memo's racy-file rule)
        for v in ("run", "plan"):   # warm both: the memo and DVC's state database
            subprocess.run(ours[v], env=env, cwd=d, check=True, capture_output=True)
            subprocess.run(theirs[v], cwd=d / "dvc", check=True, capture_output=True)
        check = subprocess.run([sys.executable, "-m", "motorlab.pipeline", "plan", "--json", "experiment=bench10"],
                               env=env, cwd=d, check=True, capture_output=True, text=True)
        stages = json.loads(check.stdout)["stages"]
        assert len(stages) == len(BENCH10_DAG) and all(s["status"] == "cached" for s in stages), stages
        out: dict[str, Any] = {"stages": len(stages), "repeat": reps, "load_before": _load()}
        for v in ("run", "plan"):
            a, b = [], []
            for _ in range(reps):   # interleaved: the machine's load hits both alike
                t0 = time.perf_counter()
                subprocess.run(ours[v], env=env, cwd=d, check=True, capture_output=True)
                a.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                r = subprocess.run(theirs[v], cwd=d / "dvc", check=True, capture_output=True, text=True)
                b.append(time.perf_counter() - t0)
            assert v != "run" or "didn't change" in r.stdout + r.stderr or "up to date" in r.stdout + r.stderr, r.stdout
            out[f"{v}_s"], out[f"dvc_{v}_s"] = float(np.median(a)), float(np.median(b))
            out[f"{v}_ratio"] = out[f"{v}_s"] / out[f"dvc_{v}_s"]
        out["load_after"] = _load()
    out["target"] = "run_ratio <= 0.5 (median of interleaved runs)"
    out["ok"] = out["run_ratio"] <= 0.5
    return out


def _reference_run(rev: str, name: str) -> dict[str, Any]:
    """Benchmark ``name`` as commit ``rev`` of this repository runs it (its own benchmarks/run.py
    and code, unpacked with git archive; this interpreter), with the load average around it."""
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "src"
        src.mkdir()
        arch = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", str(src)], input=arch.stdout, check=True)
        env = dict(os.environ, PYTHONPATH=str(src))
        load0 = _load()
        r = subprocess.run([sys.executable, str(src / "benchmarks" / "run.py"), name], env=env,
                           cwd=str(src), capture_output=True, text=True)
        res_file = src / "benchmarks" / "results" / f"{name}.json"
        if not res_file.exists():
            sys.stderr.write(r.stdout[-3000:] + r.stderr[-3000:])
            raise SystemExit(f"{name} at {rev} failed ({r.returncode})")
        out = json.loads(res_file.read_text())
    return {"rev": rev, **out, "load_before_ref": load0, "load_after_ref": _load()}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("names", nargs="*")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--reference-rev", default=None, metavar="REV",
                    help="also run each named benchmark from commit REV of this repository "
                         "(git archive into a temporary directory, this interpreter, PYTHONPATH "
                         "pointing at it), right before this checkout's run; both are printed "
                         "and written (<name>@<REV>.json)")
    a = ap.parse_args()
    extra = ROOT / "benchmarks" / "chapters.py"
    if extra.exists():
        import importlib.util

        spec = importlib.util.spec_from_file_location("bench_chapters", extra)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)  # type: ignore[union-attr]
        for k, v in getattr(mod, "BENCHES", {}).items():
            BENCHES.setdefault(k, v)
    if a.list:
        for k, v in BENCHES.items():
            print(f"{k:24s} {(v.__doc__ or '').strip().splitlines()[0]}")
        return 0
    names = a.names or [k for k, v in BENCHES.items() if not getattr(v, "slow", False)]
    out_dir = ROOT / "benchmarks" / "results"
    out_dir.mkdir(exist_ok=True)
    failed = 0
    for n in names:
        if a.reference_rev:
            ref = _reference_run(a.reference_rev, n)
            (out_dir / f"{n}@{a.reference_rev}.json").write_text(json.dumps(ref, indent=1, default=str))
            print(f"{n}@{a.reference_rev}: " + ", ".join(
                f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in ref.items()), flush=True)
        t0 = time.perf_counter()
        r = BENCHES[n]()
        r["bench_wall_s"] = time.perf_counter() - t0
        (out_dir / f"{n}.json").write_text(json.dumps(r, indent=1, default=str))
        failed += not r.get("ok", True)
        print(f"{n}: " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.items()),
              flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

"""Issue 17: `push` of a thesis-sized store to a local S3 server vs a plain s3fs `put` of the same
files (target >= 0.7x), and a cached `pull` of the thesis with nothing to transfer (<= 1 s).

The store is SYNTHETIC, built at the thesis's real keys: `motorlab plan --json experiment=thesis
scale=thesis` gives every stage key (plus the report rendering's key); each gets an entry of
random bytes committed with the store's own protocol, the sizes drawn (log-normal) to add up to
``--mb`` megabytes. So `motorlab pull experiment=thesis scale=thesis` finds every entry local,
and the push moves exactly as many files as a thesis-scale store has (not its real sizes, which
need a thesis-scale run). The S3 server is moto's standalone server in its own process on
127.0.0.1; every number is measured in the same run, best of ``--repeat``.

    python benchmarks/remote.py [--mb 200] [--repeat 3]
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

THESIS = ["experiment=thesis", "scale=thesis"]


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(store: Path) -> dict[str, str]:
    return dict(os.environ, MOTORLAB_STORE=str(store), MOTORLAB_PROGRESS="0",
                PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def thesis_keys(store: Path, cwd: Path) -> list[str]:
    from motorlab.pipeline.core import canonical

    out = subprocess.run([sys.executable, "-m", "motorlab.pipeline", "plan", "--json", *THESIS], env=_env(store),
                         cwd=cwd, check=True, capture_output=True, text=True).stdout
    stages = json.loads(out)["stages"]
    keys = [s["key"] for s in stages]
    report = next(s["key"] for s in stages if s["stage"] == "report")
    keys.append(canonical.digest({"render_of": report, "name": "thesis", "v": 1}))
    return list(dict.fromkeys(keys))     # parts share stages: each key once


def build_store(store: Path, keys: list[str], total_mb: float, seed: int = 0) -> int:
    from motorlab.pipeline.store.serialize import encode
    from motorlab.pipeline.store.store import Store

    s = Store(store)
    rng = np.random.default_rng(seed)
    w = rng.lognormal(0.0, 1.5, len(keys))
    sizes = np.maximum(1024, (w / w.sum() * total_mb * 1e6).astype(int))
    for k, n in zip(keys, sizes):
        kind, parts = encode({"x": rng.integers(0, 255, int(n), dtype=np.uint8)})
        s.commit(k, kind, parts, {"stage": "synthetic"})
    return int(sizes.sum())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mb", type=float, default=200.0, help="total size of the synthetic store (MB)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    port = _port()
    endpoint = f"http://127.0.0.1:{port}"
    os.environ.update({"AWS_ACCESS_KEY_ID": "bench", "AWS_SECRET_ACCESS_KEY": "bench",
                       "AWS_DEFAULT_REGION": "us-east-1", "AWS_ENDPOINT_URL": endpoint,
                       "AWS_EC2_METADATA_DISABLED": "true"})
    server = subprocess.Popen([sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        import boto3
        import s3fs

        from motorlab.pipeline.store.remote import Remote
        from motorlab.pipeline.store.store import Store

        c = boto3.client("s3", endpoint_url=endpoint)
        for _ in range(100):
            try:
                c.list_buckets()
                break
            except Exception:
                time.sleep(0.1)
        with tempfile.TemporaryDirectory() as d:
            d = Path(d)
            store = d / "store"
            keys = thesis_keys(store, d)
            nbytes = build_store(store, keys, args.mb)
            st = Store(store)
            files = []
            for k in keys:
                files.append(st.manifest_path(k))
                files += [st.object_path(o["digest"]) for o in st.manifest(k)["outputs"]]
            push_t, put_t = [], []
            for i in range(args.repeat):       # alternate, each into a fresh bucket
                b1, b2 = f"push{i}{uuid.uuid4().hex[:6]}", f"put{i}{uuid.uuid4().hex[:6]}"
                c.create_bucket(Bucket=b1)
                c.create_bucket(Bucket=b2)
                r = Remote("bench", f"s3://{b1}/cache")
                t0 = time.perf_counter()
                res = r.push(st, keys)
                push_t.append(time.perf_counter() - t0)
                assert len(res.transferred) == len(keys), (len(res.transferred), len(keys))
                fs = s3fs.S3FileSystem(endpoint_url=endpoint, skip_instance_cache=True)
                t0 = time.perf_counter()
                fs.put([str(f) for f in files], [f"{b2}/cache/{f.relative_to(store).as_posix()}" for f in files])
                put_t.append(time.perf_counter() - t0)
            # a cached pull: everything is local, nothing to transfer
            r = Remote("bench", f"s3://{b1}/cache")
            pull_t = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                res = r.pull(st, keys)
                pull_t.append(time.perf_counter() - t0)
                assert not res.transferred and res.skipped == len(keys)
            env = _env(store)
            cli = [sys.executable, "-m", "motorlab.pipeline"]

            def best(cmd: list[str]) -> float:
                ts = []
                for _ in range(args.repeat):
                    t0 = time.perf_counter()
                    p = subprocess.run(cmd, env=env, cwd=d, capture_output=True, text=True)
                    ts.append(time.perf_counter() - t0)
                    assert p.returncode == 0, p.stderr[-2000:]
                return min(ts)
            # the CLI pull resolves the remote by URL through the config block
            cli_pull = best(cli + ["pull", *THESIS, f"remote.url=s3://{b1}/cache"])
            cli_key = best(cli + ["key", *THESIS])   # the same composition and keys, no pull
        result = {
            "store": f"synthetic at the thesis's {len(keys)} keys (thesis plan + rendering), "
                     f"{len(files)} files, {nbytes / 1e6:.0f} MB",
            "push_s": min(push_t), "s3fs_put_s": min(put_t),
            "push_vs_put": min(put_t) / min(push_t), "push_target": ">= 0.7",
            "push_ok": min(put_t) / min(push_t) >= 0.7,
            "cached_pull_s": min(pull_t), "cli_pull_s": cli_pull, "cli_key_s": cli_key,
            "cli_pull_overhead_s": cli_pull - cli_key,
            "pull_target": "<= 1 s (the pull itself; the CLI's composition of the thesis is cli_key_s)",
            "pull_ok": min(pull_t) <= 1.0 and cli_pull - cli_key <= 1.0,
        }
    finally:
        server.terminate()
        server.wait(10)
    print(json.dumps(result, indent=1))
    out = ROOT / "benchmarks" / "results" / "remote.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()

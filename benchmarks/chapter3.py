"""Chapter 3 (tables 3.1 + 3.2) cold, this code against a reference implementation, same run.

    python benchmarks/chapter3.py --scale quick --reference /path/to/main/venv/bin/motorlab

runs ``motorlab run experiment=table_3_1`` then ``experiment=table_3_2`` (sharing one fresh store,
as ``experiment=thesis`` does) first with the reference executable (default: this checkout with
today's chapter 3: ``plant=face pipeline=face_inverse_serial``), then with this checkout's
defaults (``plant=face_coupled``, local search one case per chunk), and prints both wall times,
their ratio, the machine's load average and the two report tables. The two runs are sequential,
so they see similar load; repeat and compare ratios, not absolute seconds, on a shared machine.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _run(cmd: list[str], store: Path, out: Path, extra: list[str]) -> float:
    env = dict(os.environ, MOTORLAB_STORE=str(store))
    t0 = time.perf_counter()
    for exp in ("table_3_1", "table_3_2"):
        args = cmd + ["run", f"experiment={exp}", *extra, f"hydra.run.dir={out / exp}"]
        r = subprocess.run(args, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            sys.stderr.write(r.stdout[-3000:] + r.stderr[-3000:])
            raise SystemExit(f"{' '.join(args)} failed ({r.returncode})")
    return time.perf_counter() - t0


def _tables(out: Path) -> str:
    txt = []
    for exp in ("table_3_1", "table_3_2"):
        for f in sorted((out / exp).rglob("*.csv")):
            if f.name in ("table.csv", f"{exp}.csv") or f.parent.name == "report":
                txt.append(f"--- {f.relative_to(out)}\n{f.read_text()[:1500]}")
                break
    return "\n".join(txt)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", default="quick", choices=["quick", "thesis"])
    ap.add_argument("--reference", default=None,
                    help="motorlab executable of the reference implementation (e.g. today's main); "
                         "default: this checkout with plant=face pipeline=face_inverse_serial")
    ap.add_argument("--only", choices=["new", "reference"], default=None)
    ap.add_argument("--workdir", default=None)
    a = ap.parse_args(argv)
    me = [str(Path(sys.executable).with_name("motorlab"))]
    work = Path(a.workdir or tempfile.mkdtemp(prefix="ch3bench-"))
    res = {}
    plan = []
    if a.only in (None, "reference"):
        ref = [a.reference] if a.reference else me
        ref_extra = [] if a.reference else ["plant=face", "pipeline=face_inverse_serial"]
        plan.append(("reference", ref, ref_extra + ["plant=face"] if a.reference else ref_extra))
    if a.only in (None, "new"):
        plan.append(("new", me, []))
    for name, cmd, extra in plan:
        store = work / f"store-{name}"
        shutil.rmtree(store, ignore_errors=True)
        load0 = os.getloadavg()[0]
        res[name] = _run(cmd, store, work / f"runs-{name}", [f"scale={a.scale}", *extra])
        print(f"{name:9s}: chapter 3 cold at scale={a.scale}: {res[name]:7.1f} s "
              f"(load average {load0:.1f} → {os.getloadavg()[0]:.1f}; {' '.join(cmd + extra)})",
              flush=True)
    if len(res) == 2:
        print(f"ratio reference / new = {res['reference'] / res['new']:.2f}×")
    for name in res:
        print(f"=== {name}\n{_tables(work / f'runs-{name}')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

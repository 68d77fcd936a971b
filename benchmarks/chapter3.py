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


def micro(n_solves: int = 100, iterations: int = 15) -> dict:
    """Same process, same load: the two dominant costs of chapter 3 on today's membrane
    (``FacePlant``: one Newton per pose, lattice filled on demand; the search's perturbations
    solved from the lattice) and on ``face_coupled`` (batched Newton, full lattice, perturbations
    warm-started from the current policy). Fresh plants, so lattice fills are included."""
    import numpy as np

    from motorlab.plants.face import FacePlant
    from motorlab.plants.face.coupled import CoupledFacePlant
    from motorlab.plants.face.metrics import pose_errors
    from motorlab.stages.face_search import KohlStoneLocalSearch

    U = np.random.default_rng(0).uniform(size=(n_solves, 7))
    out = {}
    for name, plant in (("face", FacePlant()), ("face_coupled", CoupledFacePlant())):
        t0 = time.perf_counter()
        plant.settle_batch(U)
        t1 = time.perf_counter()
        target = plant.pose(np.array([1.0, 0, 0, 0, 0, 1.0, 0]))
        r = np.full(163, 0.1)

        def err(p, target=target):
            a, m = pose_errors(p, target, r, None)
            return float(a), float(m)

        near = getattr(plant, "pose_batch_near", None)
        ctrl = KohlStoneLocalSearch(max_iter=iterations, max_fails=100000)
        plant.reset()
        t2 = time.perf_counter()
        ctrl.run(np.full(7, 0.5), pose_fn=plant.pose, error_fn=err, rng=np.random.default_rng(1),
                 pose_batch_fn=plant.pose_batch, pose_near_fn=near)
        t3 = time.perf_counter()
        out[name] = {"solves_s": t1 - t0, "search_s": t3 - t2}
        print(f"{name:13s}: {n_solves} random poses {t1 - t0:6.1f} s; {iterations} local-search "
              f"iterations {t3 - t2:6.1f} s", flush=True)
    print(f"ratios face / face_coupled: poses {out['face']['solves_s'] / out['face_coupled']['solves_s']:.1f}×, "
          f"local search {out['face']['search_s'] / out['face_coupled']['search_s']:.1f}× "
          f"(load average {os.getloadavg()[0]:.1f})")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", default="quick", choices=["quick", "thesis"])
    ap.add_argument("--reference", default=None,
                    help="motorlab executable of the reference implementation (e.g. today's main); "
                         "default: this checkout with plant=face pipeline=face_inverse_serial")
    ap.add_argument("--only", choices=["new", "reference"], default=None)
    ap.add_argument("--workdir", default=None)
    ap.add_argument("--micro", action="store_true",
                    help="only the same-process solve / local-search comparison (a minute or two)")
    a = ap.parse_args(argv)
    if a.micro:
        micro()
        return 0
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

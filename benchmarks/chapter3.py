"""Chapter 3 (tables 3.1 + 3.2) cold, this code against a reference implementation, same run.

    python benchmarks/chapter3.py --scale quick --reference-rev main
    python benchmarks/chapter3.py --scale quick --reference /path/to/main/venv/bin/motorlab

runs ``motorlab run experiment=table_3_1`` then ``experiment=table_3_2`` (sharing one fresh store,
as ``experiment=thesis`` does) first with the reference, then with this checkout's defaults, and
prints both wall times and CPU seconds (runs and workers), their ratios, the stage times of both
(from the runs' logs), the machine's load average, and whether the report tables agree in every result column (timing columns
excluded). The reference is one of: ``--reference-rev REV`` (that commit of this repository,
unpacked with ``git archive`` into a temporary directory and run with this interpreter and
``PYTHONPATH`` pointing at it — the same venv, so only the code differs); ``--reference EXE``
(another installation's ``motorlab``); or, by default, this checkout with today's membrane
(``plant=face pipeline=face_inverse_serial``). The two runs are sequential, so they see similar
load; repeat and compare ratios, not absolute seconds, on a shared machine.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _cpu_children() -> float:
    """CPU seconds (user + system) of this process's finished children so far (the runs and
    their worker processes): on a shared machine far less sensitive to the load than wall time."""
    import resource

    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _code_of(cmd: list[str], env: dict[str, str], cwd: Path, module: str = "motorlab.stages.face") -> str:
    """The file ``module`` is imported from by ``cmd``'s interpreter (a check that
    a --reference-rev run runs the unpacked tree, not this checkout)."""
    py = cmd[0] if cmd[1:2] == ["-m"] else sys.executable
    r = subprocess.run([py, "-c", f"import {module} as f; print(f.__file__)"], env=env,
                       capture_output=True, text=True, cwd=str(cwd))
    return r.stdout.strip() or r.stderr.strip()[-200:]


CHAPTER3 = ("table_3_1", "table_3_2")


def _run(cmd: list[str], store: Path, out: Path, extra: list[str],
         env_extra: dict[str, str] | None = None, experiments: tuple[str, ...] = CHAPTER3,
         module: str = "motorlab.stages.face") -> tuple[float, dict[str, float]]:
    """Wall seconds of the ``experiments`` (run one after the other on one store) and the stage
    times ``{"table_x_y/stage": s}`` the runs logged (stages computed here; chunks of sharded
    stages are part of their stage), plus ``"cpu_s"``: CPU seconds of the runs and their workers."""
    env = dict(os.environ, MOTORLAB_STORE=str(store), **(env_extra or {}))
    env.setdefault("OMP_NUM_THREADS", "1")
    out.mkdir(parents=True, exist_ok=True)
    print(f"  code: {_code_of(cmd, env, out.parent, module)}", flush=True)
    cpu0 = _cpu_children()
    t0 = time.perf_counter()
    stages: dict[str, float] = {}
    for exp in experiments:
        args = cmd + ["run", f"experiment={exp}", *extra, f"hydra.run.dir={out / exp}"]
        # cwd outside any checkout: ``python -m motorlab`` puts the cwd first on sys.path, which
        # would shadow a --reference-rev tree on PYTHONPATH with the checkout one stands in
        r = subprocess.run(args, env=env, capture_output=True, text=True, cwd=str(out.parent))
        if r.returncode != 0:
            sys.stderr.write(r.stdout[-3000:] + r.stderr[-3000:])
            raise SystemExit(f"{' '.join(args)} failed ({r.returncode})")
        for name, sec in _STAGE_RE.findall(r.stdout + r.stderr):
            stages[f"{exp}/{name}"] = float(sec)
    wall = time.perf_counter() - t0
    stages["cpu_s"] = _cpu_children() - cpu0
    return wall, stages


_STAGE_RE = re.compile(r"- (\S+): (?:computed here|done) in ([0-9.]+) s")  # "done": older revisions


def _report_csvs(out: Path, experiments: tuple[str, ...] = CHAPTER3) -> dict[str, Path]:
    return {f"{exp}/{f.name}": f for exp in experiments
            for f in sorted((out / exp / "report").glob("*.csv"))}


def compare_reports(a: Path, b: Path, experiments: tuple[str, ...] = CHAPTER3) -> list[str]:
    """Differences between two runs' report CSVs in every column that is not a timing
    (``*wall*``, ``*time*``); an empty list means identical tables."""
    import pandas as pd

    fa, fb = _report_csvs(a, experiments), _report_csvs(b, experiments)
    diffs = [f"{k}: only in one run" for k in sorted(set(fa) ^ set(fb))]
    for k in sorted(set(fa) & set(fb)):
        da, db = pd.read_csv(fa[k]), pd.read_csv(fb[k])
        timing = [c for c in da.columns if "wall" in c or "time" in c]
        da, db = da.drop(columns=timing), db.drop(columns=timing, errors="ignore")
        # tables of (quantity, value) rows: drop the rows that are timings too
        first = da.columns[0] if len(da.columns) else None
        if first is not None and not pd.api.types.is_numeric_dtype(da[first]):
            da = da[~da[first].astype(str).str.contains("time", case=False)].reset_index(drop=True)
            db = db[~db[first].astype(str).str.contains("time", case=False)].reset_index(drop=True)
        if list(da.columns) != list(db.columns) or da.shape != db.shape:
            diffs.append(f"{k}: columns or shape differ")
            continue
        for c in da.columns:
            if not da[c].equals(db[c]):
                diffs.append(f"{k}: column {c!r} differs")
    return diffs


def _tables(out: Path, experiments: tuple[str, ...] = CHAPTER3) -> str:
    txt = []
    for k, f in _report_csvs(out, experiments).items():
        if not f.name.startswith("search_details"):
            txt.append(f"--- {k}\n{f.read_text()[:1500]}")
    return "\n".join(txt)


def _unpack(rev: str, dest: Path) -> Path:
    """The tree of commit ``rev`` of this repository, unpacked into ``dest`` (git archive)."""
    repo = Path(__file__).resolve().parents[1]
    dest.mkdir(parents=True, exist_ok=True)
    arch = subprocess.run(["git", "-C", str(repo), "archive", rev], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=arch.stdout, check=True)
    return dest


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
    ap.add_argument("--reference-rev", default=None,
                    help="a commit of this repository as the reference (git archive into a "
                         "temporary directory, run with this venv), e.g. main")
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
    res: dict[str, float] = {}
    stages: dict[str, dict[str, float]] = {}
    cpus: dict[str, float] = {}
    plan = []
    if a.only in (None, "reference"):
        if a.reference_rev:
            src = _unpack(a.reference_rev, work / "reference-src")
            plan.append(("reference", [sys.executable, "-m", "motorlab"], [],
                         {"PYTHONPATH": str(src)}, f"{a.reference_rev} ({src})"))
        elif a.reference:
            plan.append(("reference", [a.reference], ["plant=face"], {}, a.reference))
        else:
            plan.append(("reference", me, ["plant=face", "pipeline=face_inverse_serial"], {},
                         "this checkout, plant=face pipeline=face_inverse_serial"))
    if a.only in (None, "new"):
        plan.append(("new", me, [], {}, "this checkout"))
    for name, cmd, extra, env_extra, what in plan:
        store = work / f"store-{name}"
        shutil.rmtree(store, ignore_errors=True)
        load0 = os.getloadavg()[0]
        res[name], stages[name] = _run(cmd, store, work / f"runs-{name}", [f"scale={a.scale}", *extra],
                                       env_extra)
        cpu = stages[name].pop("cpu_s")
        cpus[name] = cpu
        print(f"{name:9s}: chapter 3 cold at scale={a.scale}: {res[name]:7.1f} s wall, "
              f"{sum(stages[name].values()):7.1f} s in stages, {cpu:7.1f} CPU s (load average {load0:.1f} → "
              f"{os.getloadavg()[0]:.1f}; {what})", flush=True)
    if len(res) == 2:
        print(f"ratio reference / new = {res['reference'] / res['new']:.2f}× wall, "
              f"{sum(stages['reference'].values()) / sum(stages['new'].values()):.2f}× in stages, "
              f"{cpus['reference'] / cpus['new']:.2f}× in CPU seconds")
        names = list(dict.fromkeys([*stages["reference"], *stages["new"]]))
        print(f"{'stage':45s} {'reference':>10s} {'new':>10s}")
        for n in names:
            r, w = stages["reference"].get(n), stages["new"].get(n)
            print(f"{n:45s} {'' if r is None else f'{r:10.2f}':>10s} {'' if w is None else f'{w:10.2f}':>10s}")
        diffs = compare_reports(work / "runs-reference", work / "runs-new")
        print("report tables: identical in every result column" if not diffs
              else "report tables differ:\n  " + "\n  ".join(diffs))
    for name in res:
        print(f"=== {name}\n{_tables(work / f'runs-{name}')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

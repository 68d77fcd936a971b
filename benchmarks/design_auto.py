"""`design.high: auto` (issue 18) against the thesis-scale simulate stage it serves.

The ``design_range`` stage's ``auto`` search (pilot settles + bisection) is timed, then the
simulate stage on the thesis-scale training design (grid, ``n = 39000``) drawn in the box it
chose; the number reported is the ratio auto / simulate (target: ≤ 0.10), both measured in this
run on the same machine. ``--fraction f`` times an evenly spaced ``f`` of the 39,000 rows and
scales the time by ``1 / f`` (settling cost is per row), reported as such.

    python benchmarks/design_auto.py                      # the strong test arm (degenerate)
    python benchmarks/design_auto.py --model finger       # the repo's finger
    python benchmarks/design_auto.py --fraction 0.25

Models: ``strong_arm`` = ``tests/models/arm2_muscles.xml`` with 30x muscle forces (written to a
temporary directory; every equilibrium of the full range rests on a joint limit), ``arm2`` =
the test model as is, ``finger`` = ``plants/finger/scene.xml``.
"""
from __future__ import annotations

import argparse
import json
import platform
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def plant_for(name: str, tmp: Path):
    from motorlab.plants.finger import Finger
    from motorlab.plants.mjcf import MjcfPlant

    if name == "finger":
        return Finger()
    src = ROOT / "tests" / "models" / "arm2_muscles.xml"
    if name == "arm2":
        return MjcfPlant(model=str(src), site="hand", keyframe="mid", speed_tol=2e-3)
    if name == "strong_arm":
        f = tmp / "strong_arm.xml"
        f.write_text(re.sub(r'force="(\d+)"', lambda m: f'force="{int(m.group(1)) * 30}"', src.read_text()))
        return MjcfPlant(model=str(f), site="hand")
    raise SystemExit(f"--model: {name!r} is not one of strong_arm, arm2, finger")


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="strong_arm")
    ap.add_argument("--n", type=int, default=39000, help="thesis-scale training samples (39000)")
    ap.add_argument("--fraction", type=float, default=1.0, help="time this fraction of the rows")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)

    from motorlab.stages import design
    from motorlab.stages.simulate import equilibria

    with tempfile.TemporaryDirectory() as tmp:
        plant = plant_for(a.model, Path(tmp))
        cfg = {"kind": "grid", "levels": None, "subset": "even", "high": "auto"}
        t0 = time.perf_counter()
        box = design.ranges(plant=plant, design=cfg, rng=np.random.default_rng(0))
        t_auto = time.perf_counter() - t0
        U = design.sample(kind="grid", n=a.n, dim=len(plant.muscles), rng=np.random.default_rng(0))
        rows = np.round(np.linspace(0, a.n - 1, max(1, int(round(a.fraction * a.n))))).astype(int)
        t0 = time.perf_counter()
        out = equilibria(design=U[rows], plant=plant, bounds=box)
        t_sim = (time.perf_counter() - t0) * a.n / len(rows)
    ok = out["converged"]
    res = {"model": a.model, "n": a.n, "rows_timed": int(len(rows)), "auto_s": t_auto,
           "simulate_s" + ("" if len(rows) == a.n else "_scaled"): t_sim, "ratio": t_auto / t_sim,
           "pilot_settles": box["info"].get("evaluations"), "pilot": box["info"].get("pilot"),
           "high": box["high"].round(4).tolist(),
           "fraction_settled": float(ok.mean()),
           "fraction_at_limit": float(out["at_limit"][ok].mean()) if ok.any() else None,
           "host": platform.node(), "python": platform.python_version()}
    print(json.dumps(res, indent=1))
    print(f"auto / thesis-scale simulate = {res['ratio']:.3f} (target <= 0.10)")
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    main()

"""Where a cold thesis run spends its time: each stage's share of the summed stage compute time.

    python benchmarks/thesis_cold.py                      # run experiment=thesis cold (temporary store)
    python benchmarks/thesis_cold.py scale=quick          # extra overrides go to the run
    python benchmarks/thesis_cold.py --from RUN_DIR       # read a finished run's report/provenance.json

Prints the wall time, the load average before and after, the stages by compute time (top 25,
with their share), and the shares by chapter (the composite's part prefix) and by stage kind
(the name without its part and label). Writes benchmarks/results/thesis_cold.json.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _load() -> str:
    try:
        return " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "?"


def _run(overrides: list[str]) -> tuple[Path, float, str, str]:
    d = Path(tempfile.mkdtemp(prefix="thesis_cold_"))
    env = dict(os.environ, MOTORLAB_STORE=str(d / "store"), OMP_NUM_THREADS=os.environ.get("OMP_NUM_THREADS", "1"),
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    before = _load()
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "motorlab.pipeline", "run", "experiment=thesis", *overrides,
                        f"hydra.run.dir={d / 'run'}"], cwd=d, env=env)
    wall = time.perf_counter() - t0
    if p.returncode:
        raise SystemExit(f"thesis run failed (exit {p.returncode})")
    return d / "run", wall, before, _load()


def shares(timings: dict[str, dict]) -> dict:
    computed = {n: float(t.get("compute_s") or 0.0) for n, t in timings.items() if not t.get("cached")}
    total = sum(computed.values()) or 1.0
    by_part: dict[str, float] = defaultdict(float)
    by_kind: dict[str, float] = defaultdict(float)
    for n, s in computed.items():
        part, _, rest = n.rpartition("/")
        by_part[part or "(top)"] += s
        by_kind[rest.split("[")[0]] += s
    top = sorted(computed.items(), key=lambda kv: -kv[1])
    return {"total_stage_s": total, "stages_computed": len(computed), "stages_cached": len(timings) - len(computed),
            "top": [[n, s, s / total] for n, s in top[:25]],
            "by_part": sorted(([k, v, v / total] for k, v in by_part.items()), key=lambda r: -r[1]),
            "by_kind": sorted(([k, v, v / total] for k, v in by_kind.items()), key=lambda r: -r[1])[:15]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--from", dest="src", help="a finished run directory (its report/provenance.json)")
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args()
    if a.src:
        run_dir, wall, before, after = Path(a.src), None, "?", "?"
    else:
        run_dir, wall, before, after = _run(a.overrides)
    prov = json.loads((run_dir / "report" / "provenance.json").read_text())
    out = {"run": str(run_dir), "commit": (prov.get("code") or {}).get("motorlab", {}).get("commit")
           if isinstance(prov.get("code"), dict) else None,
           "wall_s": wall if wall is not None else prov.get("wall_s"), "load_before": before, "load_after": after,
           **shares(prov["timings"])}
    print(f"thesis cold: wall {out['wall_s']:.0f} s, stage compute {out['total_stage_s']:.0f} s over "
          f"{out['stages_computed']} stages ({out['stages_cached']} cached); load {before} -> {after}")
    print("\nby chapter (part):")
    for k, v, f in out["by_part"]:
        print(f"  {k:34s} {v:8.1f} s  {100 * f:5.1f} %")
    print("\nby stage kind:")
    for k, v, f in out["by_kind"]:
        print(f"  {k:34s} {v:8.1f} s  {100 * f:5.1f} %")
    print("\nlargest stages:")
    for k, v, f in out["top"]:
        print(f"  {k:60s} {v:8.1f} s  {100 * f:5.1f} %")
    res = ROOT / "benchmarks" / "results"
    res.mkdir(exist_ok=True)
    (res / "thesis_cold.json").write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Chapter 5 (tables 5.1 + 5.2) cold, this code against a reference revision, same command.

    python benchmarks/chapter5.py --scale quick --reference-rev b6f9fb1
    python benchmarks/chapter5.py --scale thesis --reference-rev b6f9fb1

runs ``motorlab run experiment=table_5_1`` then ``experiment=table_5_2`` (sharing one fresh store,
as ``experiment=thesis`` does) first with the reference, then with this checkout, and prints both
wall times and CPU seconds (runs and workers), their ratios (new / reference: the issue's goal is
"chapter-5 thesis-scale wall time not above 1.2x"), the stage times of both (from the runs' logs),
the machine's load average, and which report tables differ in a result column (timings excluded;
a reference from before a change of the controllers differs by design). The reference is
``--reference-rev REV`` (that commit of this repository unpacked with ``git archive`` and run with
this interpreter, ``PYTHONPATH`` pointing at it: the same venv, so only the code differs) or
``--reference EXE`` (another installation's ``motorlab``). The two runs are sequential, so they
see similar load; on a shared machine compare the ratios, CPU seconds first, not absolute seconds.
The mechanics are benchmarks/chapter3.py's, with chapter 5's experiments.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.chapter3 import _run, _tables, _unpack, compare_reports  # noqa: E402

CHAPTER5 = ("table_5_1", "table_5_2")
#: a module of the chapter-5 stages: the code check prints which tree each run imports it from
MODULE = "motorlab.stages.tracking"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", default="quick", choices=["quick", "thesis"])
    ref = ap.add_mutually_exclusive_group(required=True)
    ref.add_argument("--reference-rev", default=None,
                     help="a commit of this repository as the reference (git archive into a "
                          "temporary directory, run with this venv), e.g. b6f9fb1")
    ref.add_argument("--reference", default=None,
                     help="motorlab executable of the reference implementation")
    ap.add_argument("--experiments", nargs="+", default=list(CHAPTER5),
                    help="the experiments to run, in order, on one store (default: %(default)s)")
    ap.add_argument("--workdir", default=None)
    a = ap.parse_args(argv)
    exps = tuple(a.experiments)
    me = [str(Path(sys.executable).with_name("motorlab"))]
    work = Path(a.workdir or tempfile.mkdtemp(prefix="ch5bench-"))
    if a.reference_rev:
        src = _unpack(a.reference_rev, work / "reference-src")
        reference = ([sys.executable, "-m", "motorlab"], {"PYTHONPATH": str(src)},
                     f"{a.reference_rev} ({src})")
    else:
        reference = ([a.reference], {}, a.reference)
    plan = [("reference", *reference), ("new", me, {}, "this checkout")]
    wall: dict[str, float] = {}
    stages: dict[str, dict[str, float]] = {}
    cpus: dict[str, float] = {}
    for name, cmd, env_extra, what in plan:
        store = work / f"store-{name}"
        shutil.rmtree(store, ignore_errors=True)
        load0 = os.getloadavg()[0]
        wall[name], stages[name] = _run(cmd, store, work / f"runs-{name}", [f"scale={a.scale}"],
                                        env_extra, experiments=exps, module=MODULE)
        cpus[name] = stages[name].pop("cpu_s")
        print(f"{name:9s}: chapter 5 cold at scale={a.scale}: {wall[name]:7.1f} s wall, "
              f"{sum(stages[name].values()):7.1f} s in stages, {cpus[name]:7.1f} CPU s (load "
              f"average {load0:.1f} -> {os.getloadavg()[0]:.1f}; {what})", flush=True)
    in_stages = {k: sum(v.values()) for k, v in stages.items()}
    # an older revision may not log its stage times in the lines _run reads: then no stage ratio
    st = (f"{in_stages['new'] / in_stages['reference']:.2f}x in stages" if in_stages["reference"]
          else "no stage times logged by the reference")
    print(f"ratio new / reference = {wall['new'] / wall['reference']:.2f}x wall, {st}, "
          f"{cpus['new'] / cpus['reference']:.2f}x in CPU seconds")
    names = list(dict.fromkeys([*stages["reference"], *stages["new"]]))
    print(f"{'stage':50s} {'reference':>10s} {'new':>10s}")
    for n in names:
        r, w = stages["reference"].get(n), stages["new"].get(n)
        print(f"{n:50s} {'' if r is None else f'{r:10.2f}':>10s} {'' if w is None else f'{w:10.2f}':>10s}")
    diffs = compare_reports(work / "runs-reference", work / "runs-new", exps)
    print("report tables: identical in every result column" if not diffs
          else "report tables differ:\n  " + "\n  ".join(diffs))
    for name in wall:
        print(f"=== {name}\n{_tables(work / f'runs-{name}', exps)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

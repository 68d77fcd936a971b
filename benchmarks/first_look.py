"""Benchmark (issue 27): the first look — ``motorlab run experiment=thesis scale=quick`` from a
cold store — on this checkout against a reference checkout (a tag or commit, checked out as a
``git worktree``), as a ratio in one run, with the machine's load beside it.

    python benchmarks/first_look.py --ref layers            # reference: tag `layers`
    python benchmarks/first_look.py --ref-checkout /work/base --ref-python /work/venvs/base/bin/python
    python benchmarks/first_look.py --stages                 # this checkout: executor.stages=1 vs auto

Each side runs in its own fresh store and output directory, one after the other (never at the
same time: on 2 cores they would slow each other). The reference runs with the interpreter given
by ``--ref-python`` (default: this one, with the reference checkout first on ``PYTHONPATH``, so
its own code runs; its dependencies must be installed there). Writes
``benchmarks/results/first_look.json``: both wall times, the ratio ours / reference, the
load average before and after each side, and each side's exit code. Goal (issue 27): ≤ 2 minutes
cold on an idle 2-core machine; a ratio is only meaningful when both sides saw the same load.

``--stages`` compares this checkout with itself: independent stages one after another
(``executor.stages=1``) against the default (``executor.stages=auto``: as many at once as there
are CPUs, at most 4), each cold in its own store, and checks that the two reports agree: every
value of ``report/thesis.csv`` but the timing rows (``*_time_s``, ``wall_s``,
``real_time_factor``) identical. Writes ``benchmarks/results/first_look_stages.json``
(``ratio_concurrent_over_sequential``, ``reports_identical``, the rows that differ).
``--keep DIR`` keeps both sides' stores and output directories there.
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

ROOT = Path(__file__).resolve().parent.parent
COMMAND = ["run", "experiment=thesis", "scale=quick", "-q"]


def load() -> float:
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


def worktree(ref: str, dst: Path) -> Path:
    """A detached ``git worktree`` of ``ref`` at ``dst`` (removed by :func:`drop_worktree`)."""
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(dst), ref],
                   check=True, capture_output=True, text=True)
    return dst


def drop_worktree(dst: Path) -> None:
    subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(dst)],
                   capture_output=True, text=True)


def cold_run(checkout: Path, python: str, tmp: Path, label: str, extra: tuple[str, ...] = ()) -> dict:
    """One cold ``experiment=thesis scale=quick`` with ``checkout``'s code; wall time and load."""
    store, out = tmp / f"store-{label}", tmp / f"out-{label}"
    env = dict(os.environ, MOTORLAB_STORE=str(store), MOTORLAB_PROGRESS="0",
               PYTHONPATH=str(checkout) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env["MOTORLAB_CONF"] = str(checkout / "conf")
    module = "motorlab.pipeline" if (checkout / "motorlab").is_dir() else "pipeline"   # before 0.2: pipeline
    cmd = [python, "-m", module, *COMMAND, *extra, f"hydra.run.dir={out}"]
    before = load()
    try:
        triple = list(os.getloadavg())   # what `uptime` prints: 1, 5, 15 minutes
    except OSError:
        triple = []
    t = time.perf_counter()
    p = subprocess.run(cmd, env=env, cwd=tmp, capture_output=True, text=True)
    wall = time.perf_counter() - t
    print(f"{label}: {wall:.1f} s (exit {p.returncode}; load {before:.1f} → {load():.1f})", flush=True)
    if p.returncode:
        print(p.stderr[-2000:], file=sys.stderr)
    return {"wall_s": wall, "exit": p.returncode, "load_before": before, "load_after": load(),
            "checkout": str(checkout), "overrides": list(extra), "report": str(out / "report"),
            "uptime_load_before": triple}


#: report rows that time something (they differ between any two runs)
TIMING_METRICS = ("build_time_s", "predict_time_s", "query_time_s", "query_time_single_s", "wall_s",
                  "real_time_factor")


def compare_reports(a: Path, b: Path) -> dict:
    """Compare two ``thesis.csv`` reports in every value but the timing rows: the rows that
    differ (part, row, metric, column, both values); empty when identical."""
    import pandas as pd

    x, y = pd.read_csv(a), pd.read_csv(b)
    if list(x.columns) != list(y.columns) or len(x) != len(y):
        return {"identical": False, "why": f"shapes {x.shape} vs {y.shape}, columns {list(x.columns)} vs {list(y.columns)}"}
    keep = ~x["metric"].astype(str).isin(TIMING_METRICS)
    if not (x["metric"] == y["metric"]).all():
        return {"identical": False, "why": "the rows are not the same metrics in the same order"}
    diffs = []
    for col in x.columns:
        u, v = x.loc[keep, col], y.loc[keep, col]
        same = (u == v) | (u.isna() & v.isna())
        for i in u.index[~same]:
            diffs.append({"part": x.at[i, "part"], "row": x.at[i, "row"], "metric": x.at[i, "metric"],
                          "column": col, "a": repr(u[i]), "b": repr(v[i])})
    return {"identical": not diffs, "compared_rows": int(keep.sum()), "timing_rows_ignored": int((~keep).sum()),
            "diffs": diffs[:50], "n_diffs": len(diffs)}


def stages_main(a: argparse.Namespace) -> int:
    """This checkout: ``executor.stages=1`` vs ``executor.stages=auto``, back to back."""
    keep = Path(a.keep) if a.keep else None
    with tempfile.TemporaryDirectory(prefix="first-look-stages-") as t:
        tmp = keep or Path(t)
        tmp.mkdir(parents=True, exist_ok=True)
        sides = [("sequential", ("executor.stages=1",)), ("concurrent", ("executor.stages=auto",))]
        if a.order == "ours-first":
            sides.reverse()
        res: dict = {label: cold_run(ROOT, sys.executable, tmp, label, extra) for label, extra in sides}
        cmp = compare_reports(Path(res["sequential"]["report"]) / "thesis.csv",
                              Path(res["concurrent"]["report"]) / "thesis.csv") \
            if all(res[s]["exit"] == 0 for s in ("sequential", "concurrent")) else {"identical": False, "why": "a run failed"}
    res["ratio_concurrent_over_sequential"] = res["concurrent"]["wall_s"] / res["sequential"]["wall_s"]
    res.update(reports_identical=cmp.get("identical"), comparison=cmp, cpus=os.cpu_count(),
               command="motorlab " + " ".join(COMMAND), goal_s=120.0, at=time.strftime("%Y-%m-%d %H:%M:%S"))
    out = Path(a.out if a.out_given else str(ROOT / "benchmarks" / "results" / "first_look_stages.json"))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    print(f"concurrent / sequential = {res['ratio_concurrent_over_sequential']:.2f} "
          f"(auto {res['concurrent']['wall_s']:.0f} s at load {res['concurrent']['load_before']:.1f}, "
          f"1 {res['sequential']['wall_s']:.0f} s at load {res['sequential']['load_before']:.1f}); "
          f"reports identical but timings: {cmp.get('identical')}")
    return 0 if cmp.get("identical") else 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--stages", action="store_true",
                   help="this checkout with executor.stages=1 against executor.stages=auto (no reference)")
    g.add_argument("--ref", help="the reference: a tag, branch or commit of this repository (a temporary worktree)")
    g.add_argument("--ref-checkout", help="the reference: an existing checkout directory (left as it is)")
    ap.add_argument("--ref-python", default=sys.executable,
                    help="the interpreter for the reference (its dependencies installed)")
    ap.add_argument("--order", choices=["ref-first", "ours-first"], default="ref-first",
                    help="which side runs first (with --stages: ref = executor.stages=1)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--keep", default=None, help="with --stages: keep both sides' stores and outputs here")
    a = ap.parse_args()
    a.out_given = a.out is not None
    if a.stages:
        return stages_main(a)
    a.out = a.out or str(ROOT / "benchmarks" / "results" / "first_look.json")
    with tempfile.TemporaryDirectory(prefix="first-look-") as t:
        tmp = Path(t)
        ref = worktree(a.ref, tmp / "ref") if a.ref else Path(a.ref_checkout).resolve()
        try:
            sides = [("reference", ref, a.ref_python), ("ours", ROOT, sys.executable)]
            if a.order == "ours-first":
                sides.reverse()
            res = {label: cold_run(co, py, tmp, label) for label, co, py in sides}
        finally:
            if a.ref:
                drop_worktree(ref)
    res["ratio_ours_over_reference"] = res["ours"]["wall_s"] / res["reference"]["wall_s"]
    res.update(ref=a.ref or a.ref_checkout, command="motorlab " + " ".join(COMMAND), cpus=os.cpu_count(),
               goal_s=120.0, at=time.strftime("%Y-%m-%d %H:%M:%S"))
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=1))
    print(f"ours / reference = {res['ratio_ours_over_reference']:.2f} "
          f"(ours {res['ours']['wall_s']:.0f} s, reference {res['reference']['wall_s']:.0f} s; goal ≤ 120 s idle)")
    return 0 if res["ours"]["exit"] == 0 and res["reference"]["exit"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())

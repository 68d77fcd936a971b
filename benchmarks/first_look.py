"""Benchmark (issue 27): the first look — ``motorlab run experiment=thesis scale=quick`` from a
cold store — on this checkout against a reference checkout (a tag or commit, checked out as a
``git worktree``), as a ratio in one run, with the machine's load beside it.

    python benchmarks/first_look.py --ref layers            # reference: tag `layers`
    python benchmarks/first_look.py --ref-checkout /work/base --ref-python /work/venvs/base/bin/python

Each side runs in its own fresh store and output directory, one after the other (never at the
same time: on 2 cores they would slow each other). The reference runs with the interpreter given
by ``--ref-python`` (default: this one, with the reference checkout first on ``PYTHONPATH``, so
its own code runs; its dependencies must be installed there). Writes
``benchmarks/results/first_look.json``: both wall times, the ratio ours / reference, the
load average before and after each side, and each side's exit code. Goal (issue 27): ≤ 2 minutes
cold on an idle 2-core machine; a ratio is only meaningful when both sides saw the same load.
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


def cold_run(checkout: Path, python: str, tmp: Path, label: str) -> dict:
    """One cold ``experiment=thesis scale=quick`` with ``checkout``'s code; wall time and load."""
    store, out = tmp / f"store-{label}", tmp / f"out-{label}"
    env = dict(os.environ, MOTORLAB_STORE=str(store), MOTORLAB_PROGRESS="0",
               PYTHONPATH=str(checkout) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env["MOTORLAB_CONF"] = str(checkout / "conf")
    module = "motorlab.pipeline" if (checkout / "motorlab").is_dir() else "pipeline"   # before 0.2: pipeline
    cmd = [python, "-m", module, *COMMAND, f"hydra.run.dir={out}"]
    before = load()
    t = time.perf_counter()
    p = subprocess.run(cmd, env=env, cwd=tmp, capture_output=True, text=True)
    wall = time.perf_counter() - t
    print(f"{label}: {wall:.1f} s (exit {p.returncode}; load {before:.1f} → {load():.1f})", flush=True)
    if p.returncode:
        print(p.stderr[-2000:], file=sys.stderr)
    return {"wall_s": wall, "exit": p.returncode, "load_before": before, "load_after": load(),
            "checkout": str(checkout)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--ref", help="the reference: a tag, branch or commit of this repository (a temporary worktree)")
    g.add_argument("--ref-checkout", help="the reference: an existing checkout directory (left as it is)")
    ap.add_argument("--ref-python", default=sys.executable,
                    help="the interpreter for the reference (its dependencies installed)")
    ap.add_argument("--order", choices=["ref-first", "ours-first"], default="ref-first")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "first_look.json"))
    a = ap.parse_args()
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

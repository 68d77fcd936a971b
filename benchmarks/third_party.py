"""Tables 4.1, 4.4 and 5.2 on third-party musculoskeletal MJCF models (issue 18, item 5).

The models come from an installed PyPI package (not vendored): MyoSuite's ``myo_sim`` models.

    pip install --no-deps myosuite==2.11.6          # the MJCF files only; MyoSuite's code is unused
    python benchmarks/third_party.py run --scale quick                    # every model, table, variant
    python benchmarks/third_party.py run --scale thesis --models myofinger --tables table_4_1
    python benchmarks/third_party.py collect --scale quick > fragment.md  # docs-ready Markdown
    python benchmarks/third_party.py collect --scale quick --into docs/third_party.md
    python benchmarks/third_party.py commands --scale quick               # the motorlab commands
    python benchmarks/third_party.py refresh --scale quick                # re-read finished runs

Each run is exactly ``motorlab run experiment=<table> scale=<scale> plant=mjcf
plant.model=<path> plant.site=<site>`` (+ the variant's overrides, e.g. ``design.high=auto``);
``ours`` is the same table on this repository's finger (no plant override). Every model has its
own store (``ROOT/store/<scale>/<model>``) so cached stages are reused across variants and reruns.
After a run the script reads the simulate stage's output (``train_data``: ``converged``,
``at_limit``, ``q``) from the store and the report's CSV, and writes one JSON per run to
``ROOT/results/``; ``collect`` turns those into Markdown. A result JSON that exists is not rerun
(``--force`` reruns; the cache then makes it quick, and the first wall time is kept otherwise).
"""
from __future__ import annotations

import argparse
import csv
import importlib.metadata
import importlib.util
import json
import os
import re
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
DEFAULT_ROOT = Path(os.environ.get("THIRD_PARTY_ROOT", REPO / "benchmarks" / "results" / "third_party"))
TABLES = ("table_4_1", "table_4_4", "table_5_2")
# variant name -> extra overrides (design ranges: issue 18 items 1 and 3)
VARIANTS: dict[str, list[str]] = {"default": [], "auto": ["design.high=auto"]}
# ``--set`` adds overrides to every run; ``--tag`` names such a variant in the results
# (e.g. ``--set plant.max_time=12 --tag cap12`` -> variant ``default+cap12``).


@dataclass(frozen=True)
class Model:
    name: str
    package: str | None      # PyPI distribution holding the MJCF (None: this repository's finger)
    path: str | None         # MJCF path inside the package
    site: str | None
    licence: str
    about: str

    def mjcf(self) -> Path:
        spec = importlib.util.find_spec(self.package)  # locate only: MyoSuite's code is not run
        if spec is None or not spec.submodule_search_locations:
            raise SystemExit(f"{self.name}: package {self.package!r} is not installed; "
                             f"pip install --no-deps {self.package}==2.11.6")
        p = Path(list(spec.submodule_search_locations)[0]) / self.path
        if not p.is_file():
            raise SystemExit(f"{self.name}: {p} not found in {self.package} "
                             f"{importlib.metadata.version(self.package)}")
        return p

    def version(self) -> str:
        if self.package is None:
            return "this repository"
        return importlib.metadata.version(self.package)

    def overrides(self) -> list[str]:
        if self.package is None:
            return []
        return ["plant=mjcf", f"plant.model={self.mjcf()}", f"plant.site={self.site}"]


MODELS: dict[str, Model] = {m.name: m for m in (
    Model("myofinger", "myosuite", "simhive/myo_sim/finger/myofinger_v0.xml", "IFtip", "Apache-2.0",
          "MyoFinger v0: index finger, 4 hinge joints, 5 muscles (extn, adabR, adabL, mflx, dflx)"),
    Model("myoelbow", "myosuite", "simhive/myo_sim/elbow/myoelbow_2dof6muscles.xml", "wrist",
          "Apache-2.0", "MyoElbow 2-DoF: shoulder elevation + elbow flexion, 6 muscles "
          "(TRIlong, TRIlat, TRImed, BIClong, BICshort, BRA); from OpenSim's arm26"),
    Model("ours", None, None, None, "this repository", "Motorlab's MuJoCo finger (plant=finger)"),
)}


# Our finger at thesis scale, when not rerun: README "Reproduction status" (last `motorlab run
# experiment=thesis`): table 4.4 1-NN 0.053 cm; 5.2 baseline 0.245 / 1.220, passive 0.071 / 0.286.
# extent_cm: the largest 5-95 % extent of our finger's training equilibria at quick scale (10.41
# cm, measured here; the thesis-scale grid spans the same box).
OURS_README: dict[str, dict[str, Any]] = {
    "thesis": {"1-NN": 0.053, "extent_cm": 10.41,
               "source": "1-NN 0.053 cm from the README's thesis-scale table 4.4; "
                         "5.2 baseline 0.245 / 1.220, passive 0.071 / 0.286 cm"}}


def _paths(root: Path, scale: str, model: str, variant: str, table: str) -> dict[str, Path]:
    tag = f"{scale}_{model}_{variant}_{table}".replace("+", "-")
    return {"store": root / "store" / scale / model, "run": root / "runs" / tag,
            "log": root / "logs" / f"{tag}.log", "result": root / "results" / f"{tag}.json"}


def command(model: Model, table: str, scale: str, variant: str, extra: list[str]) -> list[str]:
    return (["motorlab", "run", f"experiment={table}", f"scale={scale}"] + model.overrides()
            + VARIANTS[variant.split("+")[0]] + list(extra))


def train_data_stats(store: Path, key: str) -> dict[str, Any]:
    """Degeneracy of the simulate stage's output: settled fraction, at-limit fraction of the
    settled samples, 5-95 % workspace extent per axis (cm) of the settled samples."""
    import numpy as np

    sys.path.insert(0, str(REPO))
    from motorlab.pipeline.store.store import Store

    d = Store(store).load(key)
    conv = np.asarray(d["converged"], dtype=bool)
    out: dict[str, Any] = {"n": int(conv.size), "settled": int(conv.sum()),
                           "settled_frac": float(conv.mean())}
    if "at_limit" in d:
        lim = np.asarray(d["at_limit"], dtype=bool)
        out["at_limit_settled"] = int((lim & conv).sum())
        out["at_limit_frac"] = float((lim & conv).sum() / max(1, conv.sum()))
        out["free_frac"] = 1.0 - out["at_limit_frac"]
    q = np.asarray(d["q"])[conv] * 100.0
    if len(q):
        lo, hi = np.percentile(q, 5, axis=0), np.percentile(q, 95, axis=0)
        out["extent_cm"] = [float(x) for x in hi - lo]
    u = np.asarray(d["u"])
    out["u_max"] = [float(x) for x in u.max(axis=0)]
    if "reason" in d:   # why a sample did not settle (issue 18 item 4), by name
        from motorlab.plants.base import SETTLE_REASONS

        r = np.asarray(d["reason"], dtype=int)
        out["reasons"] = {name: int((r == i).sum()) for i, name in enumerate(SETTLE_REASONS)}
    return out


def range_info(store: Path, key: str) -> dict[str, Any]:
    """The design_range stage's output: the box the design was drawn in (and, for auto, how)."""
    import numpy as np

    sys.path.insert(0, str(REPO))
    from motorlab.pipeline.store.store import Store

    r = Store(store).load(key)
    return {"low": [float(x) for x in np.asarray(r["low"])],
            "high": [float(x) for x in np.asarray(r["high"])], "info": r.get("info", {})}


def derive(res: dict[str, Any], store: Path, report: Path) -> dict[str, Any]:
    """Fill a result from the run's report and the store (also for ``refresh``)."""
    prov = json.loads((report / "provenance.json").read_text())
    res["keys"] = {k: v for k, v in prov["keys"].items() if k in ("train_data", "diagnose",
                                                                  "design_range")}
    res["data"] = train_data_stats(store, prov["keys"]["train_data"])
    if "design_range" in prov["keys"]:
        res["range"] = range_info(store, prov["keys"]["design_range"])
    res["table_rows"] = _read_csv(report / f"{res['table']}.csv")
    if (report / "diagnostics.csv").is_file():
        res["diagnostics"] = _read_csv(report / "diagnostics.csv")
    return res


def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def run_one(root: Path, scale: str, model: Model, table: str, variant: str, extra: list[str],
            force: bool, python: str) -> dict[str, Any]:
    p = _paths(root, scale, model.name, variant, table)
    if p["result"].is_file() and not force:
        return json.loads(p["result"].read_text())
    for k in ("store", "log", "result"):
        (p[k] if k == "store" else p[k].parent).mkdir(parents=True, exist_ok=True)
    cmd = command(model, table, scale, variant, extra)
    env = dict(os.environ, MOTORLAB_STORE=str(p["store"]), MPLBACKEND="Agg", MOTORLAB_PROGRESS="0")
    argv = [python, "-m", "motorlab.pipeline", *cmd[1:], f"hydra.run.dir={p['run']}"]
    t0 = time.perf_counter()
    with open(p["log"], "w") as log:
        rc = subprocess.run(argv, cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - t0
    text = p["log"].read_text(errors="replace")
    res: dict[str, Any] = {
        "model": model.name, "table": table, "scale": scale, "variant": variant,
        "command": " ".join(shlex.quote(c) for c in cmd), "rc": rc, "wall_s": round(wall, 1),
        "warnings": [ln.strip() for ln in text.splitlines()
                     if re.search(r"\bWARN(ING)?\b", ln) and "motorlab" in ln],
    }
    if rc != 0:
        res["error"] = text.strip().splitlines()[-5:]
        print(f"FAILED ({rc}) {res['command']}\n  " + "\n  ".join(res["error"]), file=sys.stderr)
        p["result"].write_text(json.dumps(res, indent=1))
        return res
    derive(res, p["store"], p["run"] / "report")
    p["result"].write_text(json.dumps(res, indent=1))
    return res


# -- Markdown --------------------------------------------------------------------------------
def _f(x: Any, nd: int = 3) -> str:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    return f"{v:.{nd}g}" if abs(v) < 1000 else f"{v:.0f}"


def _load(root: Path, scale: str) -> list[dict[str, Any]]:
    out = []
    for f in sorted((root / "results").glob(f"{scale}_*.json")):
        out.append(json.loads(f.read_text()))
    return out


def _rowval(r: dict[str, Any], label_col: str, label: str, col: str) -> str:
    for row in r.get("table_rows", []):
        if row.get(label_col) == label:
            return row.get(col, "")
    return ""


def markdown(root: Path, scale: str) -> str:
    rs = _load(root, scale)
    by = {(r["model"], r["variant"], r["table"]): r for r in rs}
    models = [m for m in MODELS if any(k[0] == m for k in by)]
    variants = sorted({k[1] for k in by}, key=lambda v: (list(VARIANTS).index(v.split("+")[0]), v))
    lines = [f"### Scale `{scale}`", ""]
    # degeneracy, from whichever table ran (train_data is shared by the three tables)
    lines += ["| model | design | box: high per actuator | samples | settled | unsettled: moving / "
              "oscillating / unstable | settled free of joint limits | 5–95 % extent x / y / z (cm) "
              "| warned |", "|---|---|---|---|---|---|---|---|---|"]
    warned: dict[tuple[str, str], list[str]] = {}
    for m in models:
        for v in variants:
            r = next((by[(m, v, t)] for t in TABLES if (m, v, t) in by and "data" in by[(m, v, t)]), None)
            if r is None:
                continue
            d = r["data"]
            ws = sorted({w.split(" - ", 1)[-1] for t in TABLES
                         for w in by.get((m, v, t), {}).get("warnings", [])})
            if ws:
                warned[(m, v)] = ws
            free = f"{100 * d['free_frac']:.1f} %" if "free_frac" in d else "n/a"
            ext = " / ".join(f"{x:.2f}" for x in d.get("extent_cm", []))
            rng = r.get("range", {})
            box = ("[" + ", ".join(f"{x:.3g}" for x in rng["high"]) + "]") if rng else "ctrlrange"
            if rng.get("info", {}).get("auto"):
                inf = rng["info"]
                box += (f" (auto: pilot {inf.get('pilot')}, {inf.get('evaluations')} settles, "
                        f"pilot at-limit {100 * inf.get('at_limit', float('nan')):.0f} %"
                        f"{'' if inf.get('reached') else ', target NOT reached'})")
            rs = d.get("reasons")
            unset = " / ".join(str(rs.get(k, 0)) for k in ("moving", "oscillating", "unstable")) if rs else \
                str(d["n"] - d["settled"])
            lines.append(f"| {m} | {v} | {box} | {d['n']} | {100 * d['settled_frac']:.1f} % | {unset} "
                         f"| {free} | {ext} | {'yes' if ws else 'no'} |")
    if warned:
        lines += ["", "Warning lines printed by the runs (`diagnose` stage):", ""]
        for (m, v), ws in warned.items():
            lines += [f"- {m}, {v}: `{w}`" for w in ws]
    lines.append("")
    # table 4.1: k = 1 / 4 / 34, plus the full row
    lines += ["Table 4.1, LSH kNN reaching error (cm):", "",
              "| model | design | " + " | ".join(f"k={k}" for k in (1, 4, 7, 10, 13, 16, 19, 22, 25, 28, 31, 34)) + " |",
              "|---|---|" + "---|" * 12]
    for m in models:
        for v in variants:
            r = by.get((m, v, "table_4_1"))
            if r and "table_rows" in r:
                lines.append(f"| {m} | {v} | " + " | ".join(_f(row["error_cm"]) for row in r["table_rows"]) + " |")
    lines += ["", "Table 4.4, best of each family, reaching error (cm):", "",
              "| model | design | 1-NN | NN(10) | RF(100) | 1-NN (KD-tree) |", "|---|---|---|---|---|---|"]
    for m in models:
        for v in variants:
            r = by.get((m, v, "table_4_4"))
            if r and "table_rows" in r:
                lines.append(f"| {m} | {v} | " + " | ".join(
                    _f(_rowval(r, "predictor", lab, "error_cm"))
                    for lab in ("1-NN", "NN(10)", "RF(100)", "1-NN (KD-tree)")) + " |")
    ctrls = ("baseline", "variable_avm", "smoothed", "gain_scheduled", "passive")
    lines += ["", "Table 5.2, 3-D circle, avg / max tracking error (cm):", "",
              "| model | design | " + " | ".join(ctrls) + " | passive beats baseline (avg, max) |",
              "|---|---|" + "---|" * 6]
    for m in models:
        for v in variants:
            r = by.get((m, v, "table_5_2"))
            if r and "table_rows" in r:
                cells = [f"{_f(_rowval(r, 'controller', c, 'avg_error_cm'))} / "
                         f"{_f(_rowval(r, 'controller', c, 'max_error_cm'))}" for c in ctrls]
                try:
                    b = [float(_rowval(r, "controller", "baseline", k)) for k in ("avg_error_cm", "max_error_cm")]
                    p = [float(_rowval(r, "controller", "passive", k)) for k in ("avg_error_cm", "max_error_cm")]
                    beat = f"{'yes' if p[0] < b[0] else 'no'}, {'yes' if p[1] < b[1] else 'no'}"
                except ValueError:
                    beat = "?"
                lines.append(f"| {m} | {v} | " + " | ".join(cells) + f" | {beat} |")
    # targets
    lines += ["", "Targets (issue 18 item 5), against `ours` at this scale (1-NN from table 4.4, "
              "else 4.1; in brackets the error as % of the model's largest 5–95 % extent):", "",
              "| model | design | ≥ 80 % of settled free of limits | 1-NN ≤ 3× ours | "
              "passive < baseline (avg & max) |", "|---|---|---|---|---|"]

    def one_nn(m: str, v: str) -> tuple[float, float] | None:
        r = by.get((m, v, "table_4_4")) or by.get((m, v, "table_4_1"))
        if not r or "table_rows" not in r:
            return None
        lab, col = ("predictor", "1-NN") if r["table"] == "table_4_4" else ("k", "1")
        d = next((by[(m, v, t)]["data"] for t in TABLES if "data" in by.get((m, v, t), {})), {})
        e = float(_rowval(r, lab, col, "error_cm"))
        return e, 100 * e / max(d.get("extent_cm", [float("nan")]))

    ours = one_nn("ours", "default")
    if ours is None and scale in OURS_README:   # not rerun here: the README's last thesis run
        ours = (OURS_README[scale]["1-NN"], 100 * OURS_README[scale]["1-NN"] / OURS_README[scale]["extent_cm"])
        lines.insert(lines.index("| model | design | ≥ 80 % of settled free of limits | 1-NN ≤ 3× ours | "
                                 "passive < baseline (avg & max) |") - 1,
                     f"(`ours` not rerun at this scale: {OURS_README[scale]['source']}.)")
    for m in models:
        if m == "ours":
            continue
        for v in variants:
            if not any((m, v, t) in by for t in TABLES):
                continue
            d = next((by[(m, v, t)]["data"] for t in TABLES if "data" in by.get((m, v, t), {})), None)
            free = "?" if d is None or "free_frac" not in d else \
                f"{'yes' if d['free_frac'] >= 0.8 else 'no'} ({100 * d['free_frac']:.1f} %)"
            nn, e = "?", one_nn(m, v)
            if e and ours:
                nn = (f"{'yes' if e[0] <= 3 * ours[0] else 'no'}: {_f(e[0])} cm = "
                      f"{e[0] / ours[0]:.1f}× ({e[1]:.1f} % vs {ours[1]:.1f} %)")
            r52 = by.get((m, v, "table_5_2"))
            pb = "?"
            if r52 and "table_rows" in r52:
                b = [float(_rowval(r52, "controller", "baseline", k)) for k in ("avg_error_cm", "max_error_cm")]
                p = [float(_rowval(r52, "controller", "passive", k)) for k in ("avg_error_cm", "max_error_cm")]
                pb = "yes" if p[0] < b[0] and p[1] < b[1] else "no"
            lines.append(f"| {m} | {v} | {free} | {nn} | {pb} |")
    lines += ["", "Wall time per run (s; cached stages reused across a model's runs):", "",
              "| model | design | " + " | ".join(TABLES) + " |", "|---|---|---|---|---|"]
    for m in models:
        for v in variants:
            cells = [str(by[(m, v, t)]["wall_s"]) + ("" if by[(m, v, t)]["rc"] == 0 else " (failed)")
                     if (m, v, t) in by else "" for t in TABLES]
            if any(cells):
                lines.append(f"| {m} | {v} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("run", "collect", "commands", "refresh"):
        s = sub.add_parser(name)
        s.add_argument("--scale", default="quick", choices=["quick", "thesis"])
        s.add_argument("--root", type=Path, default=DEFAULT_ROOT)
        s.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
        s.add_argument("--tables", nargs="+", default=list(TABLES), choices=list(TABLES))
        s.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
        s.add_argument("--set", dest="extra", action="append", default=[],
                       help="one more override for every run, e.g. --set design.high=0.5")
        s.add_argument("--tag", default="", help="variant suffix for runs with --set")
        s.add_argument("--force", action="store_true", help="rerun even if a result exists")
        s.add_argument("--python", default=sys.executable)
        s.add_argument("--into", type=Path, default=None,
                       help="collect: replace the scale's <!-- begin/end third_party SCALE --> block "
                            "of this Markdown file (e.g. docs/third_party.md)")
    a = ap.parse_args(argv)
    if a.cmd == "collect":
        md = markdown(a.root, a.scale)
        if a.into is None:
            sys.stdout.write(md)
            return 0
        begin, end = f"<!-- begin third_party {a.scale} -->", f"<!-- end third_party {a.scale} -->"
        text = a.into.read_text()
        if begin not in text or end not in text:
            ap.error(f"--into: {a.into} has no {begin} ... {end} block to replace")
        head, rest = text.split(begin, 1)
        a.into.write_text(head + begin + "\n" + md + rest[rest.index(end):])
        return 0
    if a.cmd == "refresh":   # re-derive every finished result of this scale from its run
        for f in sorted((a.root / "results").glob(f"{a.scale}_*.json")):
            res = json.loads(f.read_text())
            if res["rc"] == 0:
                p = _paths(a.root, a.scale, res["model"], res["variant"], res["table"])
                f.write_text(json.dumps(derive(res, p["store"], p["run"] / "report"), indent=1))
        return 0
    failed = 0
    if a.extra and not a.tag:
        ap.error("--set needs --tag (the results of a changed command must not mix with others)")
    for model in a.models:
        m = MODELS[model]
        for variant in (f"{v}+{a.tag}" if a.tag else v for v in a.variants):
            for table in a.tables:
                if a.cmd == "commands":
                    print("MOTORLAB_STORE=" + str(_paths(a.root, a.scale, model, variant, table)["store"])
                          + " " + " ".join(shlex.quote(c) for c in command(m, table, a.scale, variant, a.extra)))
                    continue
                print(f"[{time.strftime('%H:%M:%S')}] {a.scale} {model} {variant} {table} ...", flush=True)
                r = run_one(a.root, a.scale, m, table, variant, a.extra, a.force, a.python)
                d = r.get("data", {})
                print(f"  rc={r['rc']} wall={r['wall_s']} s settled={d.get('settled_frac')} "
                      f"at_limit={d.get('at_limit_frac')} warnings={len(r.get('warnings', []))}", flush=True)
                failed += r["rc"] != 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

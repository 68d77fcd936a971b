"""README numbers generated, not typed (issue 23).

The README's thesis-scale tables are written by this script from a committed long CSV of a named
commit's thesis-scale run, ``docs/thesis_scale/thesis.csv`` (the columns of ``report/thesis.csv``:
part, row, metric, ours, thesis, diff, plus ``source`` — where each row comes from), with the
commit, the command, the load and the date beside it in ``docs/thesis_scale/SOURCE.json``.

    python benchmarks/readme_tables.py              # rewrite README.md between the markers
    python benchmarks/readme_tables.py --check      # exit 1 if README.md and the CSV disagree
    python benchmarks/readme_tables.py --add RUN_DIR [--part NAME] [--source TEXT]
        # put a run's tables into the CSV: RUN_DIR/report/thesis.csv (a thesis run: every
        # part) or RUN_DIR/report/<table>.csv (a single-table run, e.g. table_5_2: that part,
        # named --part), replacing that part's rows; records the commit and the load

Markers in README.md (any number; each names the parts and metrics it shows)::

    <!-- begin generated: thesis-scale parts=table_5_1,table_5_2 metrics=avg_error_cm,max_error_cm -->
    ... (rewritten) ...
    <!-- end generated: thesis-scale -->

General over every part of ``report/thesis.csv`` (chapters 3, 4 and 5): one table per marker,
one row per (part, row), one column per metric ("ours (thesis)"); parts the CSV does not hold
are printed as *pending* rows, never guessed.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CSV = ROOT / "docs" / "thesis_scale" / "thesis.csv"
SOURCE = ROOT / "docs" / "thesis_scale" / "SOURCE.json"
README = ROOT / "README.md"
FIELDS = ["part", "row", "metric", "ours", "thesis", "diff", "source"]
BEGIN = re.compile(r"<!-- begin generated: thesis-scale(?P<args>[^>]*)-->")
END = "<!-- end generated: thesis-scale -->"


def read_csv(path: Path = CSV) -> list[dict]:
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def write_csv(rows: list[dict], path: Path = CSV) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in FIELDS})


def fmt(x: str) -> str:
    """A number as the README prints it: 4 significant digits (what the report shows)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if v != v:
        return "—"
    if v in (0.0, 1.0) or (abs(v) >= 1e-3 and abs(v) < 1e5):
        return f"{v:.4g}"
    return f"{v:.3g}"


def _args(text: str) -> dict:
    out = {}
    for tok in text.split():
        if "=" in tok:
            k, v = tok.split("=", 1)
            out[k] = [x for x in v.split(",") if x]
    return out


def render(args: dict, rows: list[dict]) -> str:
    """The markdown table for one marker."""
    parts = args.get("parts") or sorted({r["part"] for r in rows})
    metrics = args.get("metrics") or ["avg_error_cm", "max_error_cm"]
    by = {}
    order: dict[str, list[str]] = {}
    src: dict[str, set] = {}
    for r in rows:
        by[(r["part"], r["row"], r["metric"])] = r
        if r["row"] not in order.setdefault(r["part"], []):
            order[r["part"]].append(r["row"])
        src.setdefault(r["part"], set()).add(r.get("source", ""))
    head = "| table | row | " + " | ".join(f"{m} ours (thesis)" for m in metrics) + " | source |"
    lines = [head, "|" + "---|" * (3 + len(metrics))]
    for p in parts:
        if p not in order:
            lines.append(f"| {p} | *pending* | " + " | ".join("—" for _ in metrics)
                         + " | not run at thesis scale for this CSV |")
            continue
        for row in order[p]:
            cells = []
            for m in metrics:
                r = by.get((p, row, m))
                if r is None:
                    cells.append("—")
                    continue
                t = r.get("thesis", "")
                cells.append(fmt(r["ours"]) + (f" ({fmt(t)})" if t not in ("", "nan") else ""))
            lines.append(f"| {p} | {row} | " + " | ".join(cells) + f" | {'; '.join(sorted(src[p]))} |")
    return "\n".join(lines)


def rewrite(text: str, rows: list[dict]) -> str:
    out, pos = [], 0
    for m in BEGIN.finditer(text):
        end = text.find(END, m.end())
        if end < 0:
            raise SystemExit(f"README.md: marker at offset {m.start()} has no '{END}'")
        out.append(text[pos:m.end()])
        out.append("\n" + render(_args(m.group("args")), rows) + "\n")
        pos = end
    out.append(text[pos:])
    return "".join(out)


def _git_commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except Exception:  # pragma: no cover
        return "unknown"


def add_run(run_dir: Path, part: str | None, source: str | None) -> None:
    rep = run_dir / "report"
    rows = read_csv()
    new: list[dict] = []
    if (rep / "thesis.csv").exists():
        for r in read_csv(rep / "thesis.csv"):
            new.append({**r, "source": source or f"{run_dir.name}"})
    else:
        tables = [p for p in rep.glob("table_*.csv")]
        if part is None and len(tables) == 1:
            part = tables[0].stem
        if part is None:
            raise SystemExit(f"{rep}: no thesis.csv; name the table with --part")
        t = read_csv(rep / f"{part}.csv") if (rep / f"{part}.csv").exists() else read_csv(tables[0])
        for r in t:
            lab = next(iter(r))
            for c, v in r.items():
                if c == lab or c.startswith("thesis_"):
                    continue
                try:
                    val = float(v)
                except (TypeError, ValueError):
                    continue
                ref = r.get(f"thesis_{c}", "")
                try:
                    d = val - float(ref)
                except (TypeError, ValueError):
                    ref, d = "", ""
                new.append({"part": part, "row": r[lab], "metric": c, "ours": repr(val),
                            "thesis": ref, "diff": d if d == "" else repr(d),
                            "source": source or run_dir.name})
    parts = {r["part"] for r in new}
    rows = [r for r in rows if r["part"] not in parts] + new
    write_csv(rows)
    meta = json.loads(SOURCE.read_text()) if SOURCE.exists() else {"runs": {}}
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    job = rep.parent / "job.json"
    cmd = None
    if job.exists():
        try:
            cmd = json.loads(job.read_text()).get("overrides")
        except Exception:  # pragma: no cover
            cmd = None
    commit = _git_commit()
    prov = rep / "provenance.json"      # the commit the run's code came from, when it says
    if prov.exists():
        try:
            code = json.loads(prov.read_text()).get("code", {}).get("motorlab") or {}
            if code.get("commit"):
                commit = code["commit"] + (" (dirty)" if code.get("dirty") else "")
        except Exception:  # pragma: no cover
            pass
    for p in sorted(parts):
        meta["runs"][p] = {"commit": commit, "run_dir": str(run_dir), "overrides": cmd,
                           "load_average_when_added": load, "source": source or run_dir.name}
    SOURCE.write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--add", type=Path)
    ap.add_argument("--part")
    ap.add_argument("--source")
    a = ap.parse_args(argv)
    if a.add:
        add_run(a.add, a.part, a.source)
    rows = read_csv()
    text = README.read_text()
    new = rewrite(text, rows)
    if a.check:
        if new != text:
            print("README.md's generated thesis-scale tables differ from docs/thesis_scale/"
                  "thesis.csv: run python benchmarks/readme_tables.py", file=sys.stderr)
            return 1
        return 0
    if new != text:
        README.write_text(new)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""benchmarks/chapter3.py's report comparison: timings are ignored, every other column and
every (quantity, value) row that is not a timing counts."""
from __future__ import annotations

import importlib.util

import pandas as pd

from tests.helpers import ROOT


def _bench():
    spec = importlib.util.spec_from_file_location("chapter3_bench", ROOT / "benchmarks" / "chapter3.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _write(root, table, details):
    for exp, name, df in (("table_3_2", "table_3_2.csv", table),
                          ("table_3_2", "search_details.csv", details)):
        d = root / exp / "report"
        d.mkdir(parents=True, exist_ok=True)
        df.to_csv(d / name, index=False)


def test_compare_reports_ignores_timings_only(tmp_path):
    bench = _bench()
    table = pd.DataFrame({"method": ["a", "b"], "avg_pose_error": [0.1, 0.2], "wall_s": [1.0, 2.0],
                          "predict_time_s": [0.1, 0.2]})
    details = pd.DataFrame({"quantity": ["exact", "inverse kriging build time (s)"],
                            "ours": [3.0, 11.2], "thesis": [20.0, None]})
    _write(tmp_path / "a", table, details)
    t2, d2 = table.copy(), details.copy()
    t2["wall_s"] = [5.0, 6.0]
    t2["predict_time_s"] = [9.0, 9.0]
    d2.loc[1, "ours"] = 99.0
    _write(tmp_path / "b", t2, d2)
    assert bench.compare_reports(tmp_path / "a", tmp_path / "b") == []
    t2.loc[1, "avg_pose_error"] = 0.2 + 1e-16 * 2 ** 4        # one bit-level change
    d2.loc[0, "ours"] = 4.0
    _write(tmp_path / "b", t2, d2)
    diffs = bench.compare_reports(tmp_path / "a", tmp_path / "b")
    assert diffs == ["table_3_2/search_details.csv: column 'ours' differs",
                     "table_3_2/table_3_2.csv: column 'avg_pose_error' differs"]
    (tmp_path / "b" / "table_3_2" / "report" / "search_details.csv").unlink()
    assert bench.compare_reports(tmp_path / "a", tmp_path / "b") == [
        "table_3_2/search_details.csv: only in one run", "table_3_2/table_3_2.csv: column 'avg_pose_error' differs"]

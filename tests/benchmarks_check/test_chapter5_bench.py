"""benchmarks/chapter5.py: chapter 3's run-and-compare mechanics over chapter 5's experiments."""
from __future__ import annotations

import importlib.util

import pandas as pd
import pytest

from tests.helpers import ROOT


def _bench():
    spec = importlib.util.spec_from_file_location("chapter5_bench", ROOT / "benchmarks" / "chapter5.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_compares_the_chapter_5_tables_not_chapter_3s(tmp_path):
    bench = _bench()
    t = pd.DataFrame({"controller": ["baseline", "passive"], "avg_error_cm": [0.04, 0.01],
                      "real_time_factor": [2.0, 7.0]})
    for run, df in (("a", t), ("b", t.assign(real_time_factor=[9.0, 9.0]))):
        d = tmp_path / run / "table_5_2" / "report"
        d.mkdir(parents=True)
        df.to_csv(d / "table_5_2.csv", index=False)
    assert bench.compare_reports(tmp_path / "a", tmp_path / "b", bench.CHAPTER5) == []
    t.assign(avg_error_cm=[0.04, 0.02]).to_csv(tmp_path / "b" / "table_5_2" / "report" / "table_5_2.csv",
                                              index=False)
    assert bench.compare_reports(tmp_path / "a", tmp_path / "b", bench.CHAPTER5) == [
        "table_5_2/table_5_2.csv: column 'avg_error_cm' differs"]
    # chapter 3's default experiments see none of it
    assert bench.compare_reports(tmp_path / "a", tmp_path / "b") == []


def test_a_reference_is_required(capsys):
    with pytest.raises(SystemExit) as e:
        _bench().main(["--scale", "quick"])
    assert e.value.code == 2 and "--reference" in capsys.readouterr().err


def test_stage_times_are_read_from_both_log_formats():
    """This code logs "computed here in", older revisions (a --reference-rev) "done in"."""
    log = ("[t][motorlab][INFO] - avm: done in 0.83 s (key 02f5)\n"
           "[t][motorlab][INFO] - gains: computed here in 8.49 s (key a9b2)\n"
           "[t][motorlab][INFO] - train_data: cached 71a3\n")
    from benchmarks.chapter3 import _STAGE_RE

    assert _STAGE_RE.findall(log) == [("avm", "0.83"), ("gains", "8.49")]

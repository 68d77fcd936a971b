"""benchmarks/thesis_cold.py: shares of stage compute time by stage, chapter and stage kind."""
from __future__ import annotations

import importlib.util

from tests.helpers import ROOT


def _mod():
    spec = importlib.util.spec_from_file_location("thesis_cold", ROOT / "benchmarks" / "thesis_cold.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


def test_shares_group_by_part_and_kind_and_skip_cached():
    t = {"table_5_1/select_schedule[controller=passive]": {"compute_s": 6.0},
         "table_5_1/select_schedule[controller=gain]": {"compute_s": 2.0},
         "table_4_1/simulate": {"compute_s": 2.0},
         "table_4_1/train_design": {"compute_s": 0.0, "cached": True},
         "report": {"compute_s": 0.0}}
    s = _mod().shares(t)
    assert s["total_stage_s"] == 10.0 and s["stages_computed"] == 4 and s["stages_cached"] == 1
    assert s["top"][0] == ["table_5_1/select_schedule[controller=passive]", 6.0, 0.6]
    assert s["by_part"][0] == ["table_5_1", 8.0, 0.8]
    assert dict((k, v) for k, v, _ in s["by_kind"]) == {"select_schedule": 8.0, "simulate": 2.0, "report": 0.0}

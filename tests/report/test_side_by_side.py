"""Composite parts with their own overrides, and the side-by-side variants report (issue 19 item 3)."""
from __future__ import annotations

import pandas as pd
import pytest

from motorlab.pipeline.cli.app import build, compose, part_spec, to_plain
from motorlab.pipeline.engine.graph import GraphError
from motorlab.stages.side_by_side import side_by_side, variants_report


def _graph(overrides, tmp_path, monkeypatch):
    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))
    plain = to_plain(compose(overrides))
    graph, engine, _ = build(plain, overrides)
    return graph, engine


def test_a_part_with_overrides_has_the_keys_of_that_experiment_run_alone(tmp_path, monkeypatch):
    g, e = _graph(["experiment=thesis_muscles", "scale=quick"], tmp_path, monkeypatch)
    for exp, extra, part in (("table_5_2", ["muscles=thesis"], "table_5_2_thesis_muscles"),
                             ("table_5_2", [], "table_5_2"),
                             ("table_4_1", ["muscles=thesis"], "table_4_1_thesis_muscles")):
        g1, e1 = _graph([f"experiment={exp}", "scale=quick", *extra], tmp_path, monkeypatch)
        for n in g1.nodes:
            assert e.key(f"{part}/{n}") == e1.key(n), (part, n)
    # and the two muscle models really differ: every stage from the plant on has another key
    assert e.key("table_5_2/train_data") != e.key("table_5_2_thesis_muscles/train_data")
    assert e.key("table_4_1/train_data") != e.key("table_4_1_thesis_muscles/train_data")


def test_the_composites_own_overrides_reach_every_part_and_the_parts_win(tmp_path, monkeypatch):
    # muscles=thesis on the composite: both variants use the thesis muscles, so their keys agree
    g, e = _graph(["experiment=thesis_muscles", "scale=quick", "muscles=thesis"], tmp_path, monkeypatch)
    assert e.key("table_5_2/train_data") == e.key("table_5_2_thesis_muscles/train_data")
    # a part's own override beats the composite's: muscles=mujoco on the composite, thesis in the part
    g, e = _graph(["experiment=thesis_muscles", "scale=quick", "muscles=mujoco"], tmp_path, monkeypatch)
    assert e.key("table_5_2/train_data") != e.key("table_5_2_thesis_muscles/train_data")


@pytest.mark.parametrize("entry", [
    {"name": "x"},                                                   # no experiment
    {"name": "a/b", "experiment": "table_4_1"},                      # not a file-safe name
    {"name": "x", "experiment": "table_4_1", "overrides": "muscles=thesis"},  # not a list
    {"name": "x", "experiment": "table_4_1", "overrides": ["muscles"]},       # not key=value
    {"name": "x", "experiment": "table_4_1", "extra": 1},            # unknown field
    3, "",
])
def test_a_malformed_part_is_one_clear_error(entry):
    with pytest.raises(GraphError, match=r"composite part .*expected an experiment name, or a mapping"):
        part_spec(entry)


def test_part_spec_forms():
    assert part_spec("table_4_1") == ("table_4_1", "table_4_1", [])
    assert part_spec({"name": "t_x", "experiment": "table_4_1", "overrides": ["muscles=thesis"]}) == (
        "t_x", "table_4_1", ["muscles=thesis"])


VARIANTS = [{"suffix": "", "column": "ours_a"}, {"suffix": "_b", "column": "ours_b"}]


def test_side_by_side_pairs_each_cell_with_its_variant_and_the_thesis():
    a = pd.DataFrame({"controller": ["baseline", "passive"], "avg_error_cm": [0.2, 0.1],
                      "thesis_avg_error_cm": [0.05, 0.03], "max_error_cm": [1.0, 0.5]})
    b = pd.DataFrame({"controller": ["passive", "baseline"], "avg_error_cm": [0.09, 0.3],
                      "thesis_avg_error_cm": [0.05, 0.03], "max_error_cm": [0.4, 2.0]})
    lone = pd.DataFrame({"k": [1], "error_cm": [0.5]})  # no variant: not in the table
    out = side_by_side({"t": a, "t_b": b, "u": lone}, VARIANTS)
    assert list(out.columns) == ["table", "row", "metric", "ours_a", "ours_b", "thesis"]
    assert set(out["table"]) == {"t"}
    got = {(r.row, r.metric): (r.ours_a, r.ours_b, r.thesis) for r in out.itertuples()}
    assert got[("passive", "avg_error_cm")] == (0.1, 0.09, 0.03)   # rows matched by label, not position
    assert got[("baseline", "max_error_cm")][:2] == (1.0, 2.0)
    assert pd.isna(got[("baseline", "max_error_cm")][2])
    assert len(out) == 4


def test_variants_report_puts_the_side_by_side_table_first_and_in_its_own_csv():
    a = pd.DataFrame({"controller": ["baseline", "passive"], "avg_error_cm": [0.2, 0.1]})
    b = pd.DataFrame({"controller": ["baseline", "passive"], "avg_error_cm": [0.3, 0.05]})
    claims = [{"text": "p beats b (a)", "part": "t", "column": "avg_error_cm", "chain": ["passive", "baseline"]},
              {"text": "p beats b (b)", "part": "t_b", "column": "avg_error_cm", "chain": ["passive", "baseline"]}]
    out = variants_report(tables=[{"table": a}, {"table": b}], labels=[{"part": "t"}, {"part": "t_b"}],
                          claims=claims, variants=VARIANTS)
    assert out["table_side_by_side"]["ours_b"].tolist() == [0.3, 0.05]
    md = out["files"]["thesis.md"]
    assert md.index("## side_by_side") < md.index("## t\n") < md.index("## t_b")
    assert [c["holds"] for c in out["claims"]] == [True, True]
    with pytest.raises(ValueError, match="variants must be"):
        variants_report(tables=[{"table": a}], labels=[{"part": "t"}], variants=[])

"""README's thesis-scale tables are generated from docs/thesis_scale/thesis.csv (issue 23)."""
import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("readme_tables", ROOT / "benchmarks" / "readme_tables.py")
rt = importlib.util.module_from_spec(spec)
spec.loader.exec_module(rt)


def test_readme_matches_the_committed_thesis_scale_csv():
    text = (ROOT / "README.md").read_text()
    assert rt.BEGIN.search(text), "README.md has no generated thesis-scale table"
    assert rt.rewrite(text, rt.read_csv()) == text, (
        "README.md and docs/thesis_scale/thesis.csv disagree: run python benchmarks/readme_tables.py")


def test_a_changed_number_is_caught_and_pending_parts_are_marked():
    rows = [{"part": "table_5_2", "row": "passive", "metric": "avg_error_cm", "ours": "0.05",
             "thesis": "0.0296", "diff": "0.02", "source": "x"}]
    text = ("a\n<!-- begin generated: thesis-scale parts=table_5_2,table_3_1 metrics=avg_error_cm -->\n"
            "old\n<!-- end generated: thesis-scale -->\nb\n")
    new = rt.rewrite(text, rows)
    assert "| table_5_2 | passive | 0.05 (0.0296) | x |" in new
    assert "| table_3_1 | *pending* |" in new
    assert rt.rewrite(new, rows) == new                       # idempotent
    rows[0]["ours"] = "0.06"
    assert rt.rewrite(new, rows) != new                       # a changed CSV number is caught

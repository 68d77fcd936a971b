"""Issue 27, item 2: the thesis report names its scale on every page — title, every table and
every claim — and a smaller scale's claims are marked indicative, with the thesis-scale verdict
read from the committed file beside them."""
from __future__ import annotations

import json

import pandas as pd

from motorlab.stages.report import THESIS_SCALE_CLAIMS, thesis_report

CLAIM = {"text": "1-nearest-neighbour is the most accurate reaching predictor", "part": "table_4_4",
         "column": "error_cm", "best": "1-NN"}
UNKNOWN = {"text": "A claim nobody ran at thesis scale", "part": "table_4_4", "column": "error_cm",
           "best": "RF"}


def _tables():
    return [{"table": pd.DataFrame({"predictor": ["1-NN", "RF"], "error_cm": [0.05, 0.12]})}]


def test_quick_scale_is_named_everywhere_and_claims_are_indicative():
    out = thesis_report(tables=_tables(), labels=[{"part": "table_4_4"}], claims=[CLAIM, UNKNOWN],
                        scale="quick")
    html, md = out["files"]["index.html"], out["files"]["thesis.md"]
    assert md.splitlines()[0] == "# Thesis reproduction (Bradley 2015) (quick scale, indicative)"
    assert "<title>Motorlab: thesis reproduction (quick scale, indicative)</title>" in html
    assert "## Claims of the thesis (quick scale, indicative)" in md
    assert "## table_4_4 (quick scale, indicative)" in md
    assert "Table 4.4 (quick scale, indicative)" in html          # the part's heading and table caption
    assert "at thesis scale" in html and "| at thesis scale |" in md
    known = json.loads(THESIS_SCALE_CLAIMS.read_text())["claims"][CLAIM["text"]]["holds"]
    rows = {c["claim"]: c for c in out["claims"]}
    assert rows[CLAIM["text"]]["indicative"] and rows[CLAIM["text"]]["thesis_scale_holds"] is known
    assert rows[UNKNOWN["text"]]["thesis_scale_holds"] is None
    line = next(ln for ln in md.splitlines() if ln.startswith(f"| {CLAIM['text']}"))
    assert "| yes (indicative) | yes |" in line, line
    line = next(ln for ln in md.splitlines() if ln.startswith(f"| {UNKNOWN['text']}"))
    assert "| not known |" in line, line
    assert set(out["table"]["scale"]) == {"quick"}


def test_thesis_scale_has_no_indicative_marks():
    out = thesis_report(tables=_tables(), labels=[{"part": "table_4_4"}], claims=[CLAIM], scale="thesis")
    md = out["files"]["thesis.md"]
    assert md.splitlines()[0] == "# Thesis reproduction (Bradley 2015) (thesis scale)"
    assert "indicative" not in md and "at thesis scale |" not in md


def test_every_thesis_claim_of_the_config_has_a_thesis_scale_verdict_or_is_named_unknown():
    """The committed verdicts use the configs' claim texts (a renamed claim would show 'not known')."""
    import yaml

    from tests.helpers import ROOT

    cfg = yaml.safe_load((ROOT / "conf" / "experiment" / "thesis.yaml").read_text())
    texts = [c["text"] for c in cfg["params"]["claims"]]
    known = json.loads(THESIS_SCALE_CLAIMS.read_text())["claims"]
    missing = [t for t in texts if t not in known]
    # claims the README's thesis-scale tables do not cover (newer or reworded ones) show "not known"
    assert len(texts) - len(missing) >= len(texts) // 2, missing

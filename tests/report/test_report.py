"""The thesis report: composed from chapter experiments, cached reruns, and a real browser."""
from __future__ import annotations

import shutil

import pytest

from tests.helpers import env_for, executions, motorlab
from tests.report.browser import check_page, chromium

PARTS = "params.parts=[table_4_1,table_4_4]"
QUICK = ["experiment=thesis", "scale=quick", "scale.n_train=600", "scale.n_test=40", PARTS]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("thesis")
    store, counter, cwd = tmp / "store", tmp / "counter", tmp / "cwd"
    cwd.mkdir()
    env = env_for(store, counter)
    motorlab("run", *QUICK, env=env, cwd=cwd, timeout=1200)
    first = sorted(cwd.glob("outputs/*/*/report"))
    assert len(first) == 1
    n = len(executions(counter))
    motorlab("run", *QUICK, env=env, cwd=cwd, timeout=600)
    second = sorted(set(cwd.glob("outputs/*/*/report")) - set(first))
    return {"first": first[0], "second": second[0], "executions": (n, len(executions(counter))),
            "tmp": tmp}


def test_report_has_tables_figures_claims_provenance(report):
    rep = report["first"]
    html = (rep / "index.html").read_text()
    md = (rep / "thesis.md").read_text()
    for part in ("table_4_1", "table_4_4"):
        assert f"id='{part}'" in html and f"## {part}" in md
    assert "thesis_error_cm" in html and "diff_error_cm" in html
    assert "1-nearest-neighbour is the most accurate" in md
    assert "Provenance" in html and "<!--PROVENANCE-->" not in html
    figs = list((rep / "figures").glob("*.png"))
    assert {"table_4_1__workspace.png", "table_4_4__error_vs_param.png"} <= {f.name for f in figs}
    assert (rep / "thesis.csv").read_text().count("\n") > 10


def test_cached_rerun_computes_nothing_and_writes_the_same_report(report):
    before, after = report["executions"]
    assert after == before
    a, b = report["first"], report["second"]
    assert (a / "thesis.csv").read_bytes() == (b / "thesis.csv").read_bytes()
    assert sorted(p.name for p in (a / "figures").iterdir()) == sorted(p.name for p in (b / "figures").iterdir())


@pytest.mark.skipif(chromium() is None, reason="Debian's chromium is not installed")
def test_report_renders_in_a_real_browser(report):
    res = check_page(report["first"] / "index.html", report["tmp"] / "chromium-profile")
    assert res["imgs"], "no images on the page"
    bad = [i["src"] for i in res["imgs"] if not i["ok"]]
    assert not bad, f"images that did not load: {bad}"
    assert res["tables"] and all(n > 0 for n in res["tables"]), res["tables"]
    # issue 16: nothing wider than the page at 1,280 px; every figure captioned; a working TOC
    assert res["viewport"] <= 1280 and res["page_width"] <= res["viewport"], res
    assert not res["wide"], f"tables wider than the page: {res['wide']}"
    assert not res["uncaptioned"], f"figures without a caption: {res['uncaptioned']}"
    hrefs = {t["href"] for t in res["toc"]}
    assert {"#claims", "#table_4_1", "#table_4_4", "#provenance"} <= hrefs and all(t["ok"] for t in res["toc"]), res["toc"]
    graphs = [i["src"] for i in res["imgs"] if "graph_" in i["src"]]
    if shutil.which("dot"):
        assert sorted(graphs) == ["figures/graph_table_4_1.svg", "figures/graph_table_4_4.svg"], graphs


def test_report_embeds_each_chapter_graph(report):
    html = (report["first"] / "index.html").read_text()
    assert "<!--GRAPH:" not in html and "Stage graph of table_4_1" in html and "Stage graph of table_4_4" in html
    if shutil.which("dot"):
        svg = (report["first"] / "figures" / "graph_table_4_1.svg").read_text()
        assert "<svg" in svg and "predictor[k=1]" in svg
    # the provenance block sits in its own section at the end of the page
    assert html.index("<h2>Provenance</h2>") > html.index("Stage graph of table_4_4")
    assert "<section id='provenance'>" in html


def test_report_html_comes_from_the_template_with_captions_and_collapsed_selections():
    import pandas as pd

    from motorlab.stages.report import COLLAPSE_ROWS, thesis_report

    wide = pd.DataFrame({f"column_{i}": [0.123456789, 2.0] for i in range(30)})
    wide.insert(0, "controller", ["baseline", "pass<ive>"])
    sel = pd.DataFrame({"kp": range(COLLAPSE_ROWS + 5), "avg_error_cm": 0.1})
    t = {"table": wide, "table_gain_selection": sel, "passive_trajectory": b"\x89PNG fake",
         "baseline_activations": b"\x89PNG fake", "avm_locations": b"\x89PNG fake",
         "notes": ["note <b>"]}
    out = thesis_report(tables=[t], labels=[{"part": "table_5_1"}], thesis_times={"a": "1 h"})
    h = out["files"]["index.html"]
    assert "<nav id='toc'>" in h and "href='#table_5_1'" in h and "href='#compute-time'" in h
    assert h.count("<figure>") == 3 and h.count("<figcaption>") == 3
    assert "Table 5.1: fingertip path against the target, controller passive." in h
    assert "Table 5.1: muscle activations over the task, controller baseline." in h
    assert f"<details><summary>Table 5.1: gain selection ({COLLAPSE_ROWS + 5} rows)</summary>" in h
    assert "pass&lt;ive&gt;" in h and "note &lt;b&gt;" in h and "<b>note" not in h  # escaped data
    assert "<td>0.1235</td>" in h and "<div class='scroll'><table>" in h
    assert h.count("<!--PROVENANCE-->") == 1 and h.index("<!--PROVENANCE-->") > h.index("Compute time")
    assert "<!--GRAPH:table_5_1-->" in h

"""The thesis report: composed from chapter experiments, cached reruns, and a real browser."""
from __future__ import annotations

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

"""`motorlab plan --dot / --mermaid` (issue 16): the stage graph, fan-outs grouped, stages marked."""
from __future__ import annotations

import shutil
import subprocess

import pytest

from tests.helpers import env_for, motorlab


@pytest.fixture()
def ws(tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    return cwd, env_for(tmp_path / "store")


def test_mermaid_of_table_5_1_parses_with_fanout_grouped(ws):
    from motorlab.pipeline.results.drawgraph import parse_mermaid

    cwd, env = ws
    p = motorlab("plan", "--mermaid", "experiment=table_5_1", env=env, cwd=cwd)
    g = parse_mermaid(p.stdout)
    labels = {v.split("<br/>")[0]: k for k, v in g["nodes"].items()}
    tracks = [n for n in labels if n.startswith("track[")]
    assert len(tracks) == 5 and "report" in labels
    (grp,) = [grp for grp in g["groups"].values() if grp[0].startswith("track (")]
    assert grp[0] == "track (5 variants)" and sorted(grp[1]) == sorted(labels[t] for t in tracks)
    assert all(v.endswith("to run: new") for v in g["nodes"].values())  # empty store: all to run
    assert set(g["classes"].values()) == {"run"} and len(g["classes"]) == len(g["nodes"])
    # every track variant feeds the report
    assert {a for a, kw, b in g["edges"] if b == labels["report"]} >= {labels[t] for t in tracks}


def test_dot_parses_and_marks_cached_after_a_run(ws):
    pydot = pytest.importorskip("pydot")
    cwd, env = ws
    small = ["experiment=toy", "scale.n_train=200", "scale.n_test=10"]
    motorlab("run", *small, env=env, cwd=cwd)
    dot = motorlab("plan", "--dot", *small, "learner=rf", env=env, cwd=cwd).stdout
    (graph,) = pydot.graph_from_dot_data(dot)
    nodes = {n.get_name(): n.get_label().strip('"') for n in graph.get_nodes() if n.get_name()[1:].isdigit()}
    by = {v.split("\\n")[0]: v for v in nodes.values()}
    assert set(by) == {"train_design", "design_range", "train_data", "diagnose", "test_targets", "predictor",
                       "reaching", "report"}
    assert by["train_data"].endswith("\\ncached")
    assert "to run: config learner._target_" in by["predictor"] and "to run: input" in by["reaching"]
    assert len(graph.get_edges()) == 10
    if shutil.which("dot"):
        svg = subprocess.run(["dot", "-Tsvg"], input=dot.encode(), capture_output=True, check=True).stdout
        assert b"<svg" in svg and b"predictor" in svg


def test_thesis_graph_groups_parts_and_renders(ws):
    from motorlab.pipeline.results.drawgraph import parse_mermaid

    cwd, env = ws
    p = motorlab("plan", "--mermaid", "experiment=thesis", "params.parts=[table_4_1,table_4_4]", env=env, cwd=cwd)
    g = parse_mermaid(p.stdout)
    tops = {lab for lab, _ in g["groups"].values()}
    assert {"table_4_1", "table_4_4"} <= tops
    dot = motorlab("plan", "--dot", "experiment=thesis", "params.parts=[table_4_1,table_4_4]", env=env, cwd=cwd).stdout
    if shutil.which("dot"):
        subprocess.run(["dot", "-Tsvg"], input=dot.encode(), capture_output=True, check=True)


@pytest.mark.parametrize("bad, why", [
    ("graph\n  n0[\"a\"]", "flowchart"),
    ("flowchart LR\n  subgraph g0[\"x\"]\n  n0[\"a\"]", "not closed"),
    ("flowchart LR\n  n0[\"a\"]\n  n0 -->|x| n1", "undeclared node n1"),
    ("flowchart LR\n  n0[\"a\"]\n  end", "without subgraph"),
    ("flowchart LR\n  n0[a b]", "not a flowchart statement"),
])
def test_mermaid_checker_rejects_malformed_text(bad, why):
    from motorlab.pipeline.results.drawgraph import parse_mermaid

    with pytest.raises(ValueError, match=why):
        parse_mermaid(bad)


def test_labels_with_quotes_stay_valid():
    from motorlab.pipeline.results.drawgraph import _mq, parse_mermaid

    text = "flowchart LR\n  n0[" + _mq('a "quoted" reason\nsecond line') + "]\n"
    assert parse_mermaid(text)["nodes"]["n0"] == "a #quot;quoted#quot; reason<br/>second line"


def test_report_graph_is_an_image_without_graphviz(monkeypatch, tmp_path):
    """Issue 27: where Graphviz is missing the stage graph is a PNG drawn with matplotlib, one box
    per stage, embedded as an image (the Mermaid text beside it)."""
    from motorlab.pipeline.cli.app import build, compose, to_plain
    from motorlab.pipeline.results import drawgraph

    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))
    monkeypatch.setattr(drawgraph, "dot_to_svg", lambda dot, timeout=60: None)
    graph, _, targets = build(to_plain(compose(["experiment=toy"])), ["experiment=toy"])
    files = {"index.html": f"<p><!--GRAPH:{graph.name}--></p>".encode(),
             "r.md": f"<!--GRAPH:{graph.name}-->".encode()}
    out = drawgraph.embed_graphs(files, graph, executed=["report"])
    png = out[f"figures/graph_{graph.name}.png"]
    assert png[:4] == b"\x89PNG"
    html = out["index.html"].decode()
    assert f"<img src='figures/graph_{graph.name}.png'" in html and "Mermaid text" in html
    assert "```mermaid" in out["r.md"].decode()

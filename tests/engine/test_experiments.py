"""Every shipped experiment composes, validates and builds its stage graph (nothing runs)."""
from __future__ import annotations

import pytest

from motorlab.pipeline.cli.app import build, compose, to_plain
from motorlab.pipeline.core.paths import conf_dir

EXPERIMENTS = sorted(p.stem for p in (conf_dir() / "experiment").glob("*.yaml"))


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_composes_and_builds(name, tmp_path, monkeypatch):
    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))
    overrides = [f"experiment={name}", "scale=quick"]
    plain = to_plain(compose(overrides))
    graph, _engine, _ = build(plain, overrides)
    assert graph.nodes


def test_probe_experiments_differ_from_the_thesis_tables_only_in_the_avm_probe(tmp_path,
                                                                              monkeypatch):
    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))
    for t in ("table_5_1", "table_5_2"):
        base = to_plain(compose([f"experiment={t}"]))
        probe = to_plain(compose([f"experiment={t}_probe"]))
        assert base["params"].pop("avm_probe_steps") == 1
        assert probe["params"].pop("avm_probe_steps") == 2
        assert probe.pop("name") == f"{t}_probe" and base.pop("name") == t
        avm_b = base["pipeline"]["stages"]["avm"]["with"]
        avm_p = probe["pipeline"]["stages"]["avm"]["with"]
        assert (avm_b.pop("probe_steps"), avm_p.pop("probe_steps")) == (1, 2)
        assert probe == base

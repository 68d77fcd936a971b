"""The run's first line names the experiment and its scale: the default scale is quick, and a
thesis-scale run without ``scale=thesis`` is an easy mistake (noticed twice in one session)."""
from __future__ import annotations

from motorlab.pipeline.cli.app import _scale_line


def test_quick_scale_is_named_and_marked_indicative():
    line = _scale_line("thesis", {"scale": {"name": "quick", "n_train": 10}})
    assert line.startswith("experiment thesis at scale=quick")
    assert "scale=thesis" in line and "indicative" in line


def test_thesis_scale_is_named_without_the_hint():
    assert _scale_line("table_5_1", {"scale": {"name": "thesis"}}) == "experiment table_5_1 at scale=thesis"


def test_a_config_without_scale_names_the_experiment_only():
    assert _scale_line("mine", {}) == "experiment mine"

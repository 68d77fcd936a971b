"""The README's swap-points table is true: every group and its options exist, and each row's
command composes, validates and keys (what ``motorlab plan`` does)."""
from __future__ import annotations

import re

import pytest

from motorlab.pipeline.config.presets import options
from tests.helpers import ROOT


def _rows() -> list[list[str]]:
    text = (ROOT / "README.md").read_text()
    block = text.split("| group (`conf/…`) | options | code | swap it |", 1)[1].split("\n\n", 1)[0]
    return [[c.strip() for c in ln.strip("|").split(" | ")] for ln in block.strip().splitlines()[1:]]


ROWS = _rows()


def test_every_group_is_a_row_with_its_options():
    groups = {re.search(r"`(\w+)`", r[0]).group(1): r for r in ROWS}
    assert set(groups) >= {"plant", "design", "learner", "controller", "task", "scale", "pipeline",
                           "executor", "experiment"}
    for g, row in groups.items():
        listed = set(re.findall(r"`(\w+)`", row[1]))
        assert set(options(g)) <= listed, (g, set(options(g)) - listed)


@pytest.mark.parametrize("row", ROWS, ids=[r[0].strip("`") for r in ROWS])
def test_swap_command_plans(keyed, row):
    cmd = re.search(r"`motorlab run ([^`]+)`", row[3]).group(1).split()
    group = row[0].strip("`")
    assert any(a.startswith(f"{group}=") for a in cmd), cmd
    keyed(*cmd)

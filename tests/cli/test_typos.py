"""Issue 27, item 1: a typo gets one line that names what is wrong, what is allowed and the
nearest match — for every config group and every verb that takes overrides (in-process)."""
from __future__ import annotations

from pathlib import Path

import pytest

from motorlab.pipeline.cli.main import main
from motorlab.pipeline.config.compose import group_options
from tests.helpers import ROOT

GROUPS = sorted(p.name for p in (ROOT / "conf").iterdir() if p.is_dir() and p.name != "hydra")
# verbs that compose overrides, with the arguments they need besides them
VERBS = {"run": [], "plan": [], "key": [], "pin": ["typo-pin"], "export": ["--to", "x.tar.gz"],
         "push": [], "pull": []}


def _typo(word: str) -> str:
    """A one-letter slip that keeps the word recognisable: a doubled last letter."""
    return word + word[-1]


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.fixture(autouse=True)
def _store(tmp_path, monkeypatch):
    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))
    monkeypatch.setenv("MOTORLAB_PROGRESS", "0")
    monkeypatch.chdir(tmp_path)


def test_every_group_is_covered():
    assert {"experiment", "learner", "plant", "controller", "scale", "design", "task", "muscles",
            "logger", "executor", "pipeline"} <= set(GROUPS)


@pytest.mark.parametrize("group", GROUPS)
def test_unknown_option_names_group_options_and_nearest(group, capsys):
    options = group_options(group)
    option = max(options, key=len)          # a long name: its typo has one nearest match
    exp = [] if group == "experiment" else ["experiment=toy"]
    code = main(["plan", *exp, f"{group}={_typo(option)}"])
    line = _one_line(capsys)
    assert code == 2
    assert f"group {group!r}" in line and f"did you mean {option!r}" in line, line
    assert all(o in line for o in options), line
    assert "search path" not in line and "+" not in line.split(":", 2)[1]


@pytest.mark.parametrize("override, nearest, node", [
    ("scale.n_trian=3", "n_train", "scale"),
    ("learner.n_neighbours=3", "n_neighbors", "learner"),
    ("plant.stifness=3", "stiffness", "plant"),
    ("design.lowe=0", "low", "design"),
    ("leaner.n_neighbors=3", "learner", None),
    ("sede=3", "seed", None),
])
def test_unknown_key_names_the_nearest_key_and_never_plus(override, nearest, node, capsys):
    code = main(["plan", "experiment=toy", override])
    line = _one_line(capsys)
    assert code == 2
    assert f"did you mean {nearest!r}" in line, line
    assert ("the root config" in line) if node is None else (f"config node {node!r}" in line), line
    assert "+" + override.split("=")[0] not in line and "To append" not in line, line


def test_a_plus_key_that_is_a_near_miss_points_at_the_real_key(capsys):
    code = main(["plan", "experiment=toy", "+scale.n_trian=3"])
    line = _one_line(capsys)
    assert code == 2 and "did you mean 'scale.n_train'" in line, line


@pytest.mark.parametrize("verb", sorted(VERBS))
@pytest.mark.parametrize("typo, want", [("learner=knnn", "did you mean 'knn'"),
                                        ("learner.n_neighbours=3", "did you mean 'n_neighbors'")])
def test_every_verb_gives_the_same_one_line(verb, typo, want, capsys):
    code = main([verb, *VERBS[verb], "experiment=toy", typo])
    line = _one_line(capsys)
    assert code == 2 and want in line, (verb, line)
    assert not Path("x.tar.gz").exists()    # nothing was written


def test_a_value_is_not_a_mapping(capsys):
    code = main(["plan", "experiment=toy", "learner.n_neighbors.x=3"])
    line = _one_line(capsys)
    assert code == 2 and "'learner.n_neighbors' is a value, not a mapping" in line


def test_store_flag_is_the_store_override(tmp_path, capsys):
    """`plan --store X` is accepted, and means store=X."""
    store = tmp_path / "elsewhere"
    assert main(["plan", "--store", str(store), "experiment=toy"]) == 0
    out = capsys.readouterr().out
    assert "train_design" in out
    assert (store / "validated").is_dir()


def test_run_version_names_motorlab_and_hydra(capsys):
    assert main(["run", "--version"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("motorlab ") and "hydra-core" in out

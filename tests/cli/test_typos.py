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


# -- a mapping given where the config holds a list (the chapter-5 trial, issue 23) ----------------
def test_mapping_over_a_list_names_both_kinds_and_the_ways_out(capsys):
    """``params.ch5.trial`` defaults to a list of two circles; a single mapping cannot merge into
    it. Hydra says 'Cannot merge DictConfig with ListConfig' over four lines; ours is one line
    with the two overrides that work, and both do."""
    bad = "params.ch5.trial={laps:1.0,radius_scale:0.9}"
    code = main(["plan", "experiment=table_5_1", bad])
    line = _one_line(capsys)
    assert code == 2
    assert "a mapping cannot be merged into params.ch5.trial, which is a list" in line, line
    as_list = "params.ch5.trial=[{laps:1.0,radius_scale:0.9}]"
    assert as_list in line and "~params.ch5.trial +params.ch5.trial={laps:1.0,radius_scale:0.9}" in line
    assert main(["plan", "experiment=table_5_1", as_list]) == 0
    assert main(["plan", "experiment=table_5_1", "~params.ch5.trial",
                 "+params.ch5.trial={laps:1.0,radius_scale:0.9}"]) == 0


@pytest.mark.parametrize("spec, words", [
    ("{laps:1.0,radius:0.9}", ["unknown field", "radius", "radius_scale"]),
    ("[{laps:1.0},{direction:2}]", ["trial[1].direction", "+1 or -1"]),
    ("abc", ["'abc' is not allowed", "a number of laps"]),
    ("[]", ["an empty list"]),
    ("{laps:-1}", ["trial[0].laps", "> 0"]),
    ("{centre_shift:[0.1,0.2,0.3]}", ["centre_shift", "two numbers"]),
])
def test_a_bad_trial_spec_is_refused_at_plan_time(spec, words, capsys):
    """Regression (found on 8a2a328): a bad ``params.ch5.trial`` passed the plan and failed only
    when ``select_gains`` ran. Now the plan refuses it in one line naming the stage argument."""
    over = f"params.ch5.trial={spec}" if spec.startswith("[") or spec == "abc" \
        else f"params.ch5.trial=[{spec}]"
    code = main(["plan", "experiment=table_5_1", over])
    line = _one_line(capsys)
    assert code == 2, line
    assert "argument 'trial_laps'" in line, line
    assert all(w in line for w in words), line

"""Finding and comparing results (issue 16): `motorlab runs`, `compare`, `show DIR`, latest links."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd
import pytest

from tests.helpers import env_for, motorlab

SMALL = ["experiment=toy", "scale.n_train=200", "scale.n_test=10"]


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    """A run, a 3-job sweep and a failed run, in one store (oldest to newest)."""
    tmp = tmp_path_factory.mktemp("runs")
    store, cwd = tmp / "store", tmp / "cwd"
    cwd.mkdir()
    env = env_for(store)
    motorlab("run", *SMALL, "learner=rf", env=env, cwd=cwd)
    run_dir = (cwd / "outputs" / "latest").resolve()
    motorlab("run", "-m", *SMALL, "learner.n_neighbors=1,2,3", env=env, cwd=cwd)
    sweep_dir = (cwd / "multirun" / "latest").resolve()
    p = motorlab("run", *SMALL, "plant.nan_above=0.5", env=env, cwd=cwd, check=False)
    assert p.returncode != 0
    failed_dir = (cwd / "outputs" / "latest").resolve()
    return {"store": store, "cwd": cwd, "env": env, "run": run_dir, "sweep": sweep_dir, "failed": failed_dir}


def test_runs_lists_run_sweep_and_failed_run_newest_first(ws):
    p = motorlab("runs", "--json", env=ws["env"], cwd=ws["cwd"])
    entries = json.loads(p.stdout)
    assert [(e["kind"], e["status"]) for e in entries] == [("run", "failed"), ("sweep", "ok"), ("run", "ok")]
    failed, sweep, run = entries
    assert Path(failed["dir"]) == ws["failed"] and Path(run["dir"]) == ws["run"]
    assert Path(sweep["dir"]) == ws["sweep"] and sweep["jobs"] == 3
    # overrides that differ from the experiment's defaults only (experiment=… is its own column)
    assert run["overrides"] == ["scale.n_train=200", "scale.n_test=10", "learner=rf"]
    assert "plant.nan_above=0.5" in failed["overrides"] and "failed" in failed["error"]
    assert "learner.n_neighbors=1,2,3" in sweep["overrides"]
    assert run["report"] == str(ws["run"] / "report") and run["wall_s"] > 0
    # the text listing: a header and one line per entry
    txt = motorlab("runs", env=ws["env"], cwd=ws["cwd"]).stdout.splitlines()
    assert len(txt) == 4 and txt[0].split()[:4] == ["time", "kind", "experiment", "status"]
    assert "sweep" in txt[2] and "(3/3 ok)" in txt[2]


def test_runs_filters(ws):
    env, cwd = ws["env"], ws["cwd"]
    ok = json.loads(motorlab("runs", "--json", "--status", "ok", env=env, cwd=cwd).stdout)
    assert [e["kind"] for e in ok] == ["sweep", "run"]
    bad = json.loads(motorlab("runs", "--json", "--status", "failed", env=env, cwd=cwd).stdout)
    assert len(bad) == 1 and Path(bad[0]["dir"]) == ws["failed"]
    assert json.loads(motorlab("runs", "--json", "--experiment", "nope", env=env, cwd=cwd).stdout) == []
    assert len(json.loads(motorlab("runs", "--json", "--experiment", "toy", env=env, cwd=cwd).stdout)) == 3
    p = motorlab("runs", "--status", "weird", env=env, cwd=cwd, check=False)
    assert p.returncode == 2 and "allowed values are ok, failed, partial" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_latest_links_point_at_newest(ws):
    cwd = ws["cwd"]
    assert os.path.islink(cwd / "outputs" / "latest") and os.path.islink(cwd / "multirun" / "latest")
    assert not os.path.isabs(os.readlink(cwd / "outputs" / "latest"))  # relative: survives a move
    assert (cwd / "multirun" / "latest" / "report" / "toy.csv").is_file()


def test_compare_sweep_and_run_gives_four_numeric_rows(ws, tmp_path):
    env, cwd = ws["env"], ws["cwd"]
    out = tmp_path / "cmp"
    p = motorlab("compare", str(ws["sweep"]), str(ws["run"]), "--sort", "error_cm", "--out", str(out),
                 env=env, cwd=cwd)
    df = pd.read_parquet(out / "compare.parquet")
    assert len(df) == 4
    assert {"learner", "learner.n_neighbors", "status", "error_cm"} <= set(df.columns)
    assert pd.api.types.is_float_dtype(df["error_cm"]) and pd.api.types.is_numeric_dtype(df["learner.n_neighbors"])
    assert list(df["error_cm"]) == sorted(df["error_cm"])
    # the rf run's row shows the defaults it ran with (knn's n_neighbors does not apply: empty)
    rf = df[df["learner"] == "rf"]
    assert len(rf) == 1 and pd.isna(rf["learner.n_neighbors"].iloc[0])
    assert sorted(df.loc[df["learner"] == "knn", "learner.n_neighbors"]) == [1, 2, 3]
    # the metrics are the runs' own table values
    sweep_tab = pd.read_csv(ws["sweep"] / "report" / "toy.csv")
    assert sorted(sweep_tab["error_cm"]) == sorted(df.loc[df["learner"] == "knn", "error_cm"])
    run_tab = pd.read_csv(ws["run"] / "report" / "toy.csv")
    assert rf["error_cm"].iloc[0] == run_tab["error_cm"].iloc[0]
    assert (out / "compare.csv").is_file() and (out / "compare.md").is_file()
    assert "error_cm" in p.stdout


def test_compare_by_experiment_last_n(ws):
    env, cwd = ws["env"], ws["cwd"]
    p = motorlab("compare", "--experiment", "toy", "--last", "2", env=env, cwd=cwd)
    lines = p.stdout.strip().splitlines()
    assert len(lines) == 3  # header + the failed run + the sweep's last job
    assert "failed" in lines[-1]
    p = motorlab("compare", "--experiment", "toy", "--sort", "nope", env=env, cwd=cwd, check=False)
    assert p.returncode == 2 and "--sort 'nope': not a column" in p.stderr
    p = motorlab("compare", env=env, cwd=cwd, check=False)
    assert p.returncode == 2 and "compare needs RUN arguments" in p.stderr


def test_show_accepts_run_and_sweep_directories(ws):
    env, cwd = ws["env"], ws["cwd"]
    p = motorlab("show", str(ws["run"]), env=env, cwd=cwd)
    assert "report/toy.parquet" in p.stdout and "error_cm" in p.stdout
    p = motorlab("show", str(ws["sweep"]), env=env, cwd=cwd)
    assert p.stdout.count("\n") >= 4 and "n_neighbors" in p.stdout
    p = motorlab("show", str(cwd), env=env, cwd=cwd, check=False)
    assert p.returncode == 2 and "neither a run directory" in p.stderr


def test_link_latest_replaces_and_respects_real_dirs(tmp_path):
    from motorlab.pipeline.results.runs import link_latest

    a, b = tmp_path / "outputs" / "d" / "a", tmp_path / "outputs" / "d" / "b"
    a.mkdir(parents=True)
    b.mkdir()
    assert link_latest(a, cwd=tmp_path) == tmp_path / "outputs" / "latest"
    link_latest(b, cwd=tmp_path)
    assert (tmp_path / "outputs" / "latest").resolve() == b
    (tmp_path / "multirun" / "latest").mkdir(parents=True)  # a real directory named latest stays
    s = tmp_path / "multirun" / "d" / "s"
    s.mkdir(parents=True)
    assert link_latest(s / "0", s, cwd=tmp_path) is None
    assert (tmp_path / "multirun" / "latest").is_dir() and not (tmp_path / "multirun" / "latest").is_symlink()


def test_differing_overrides_against_composed_defaults():
    from motorlab.pipeline.results.runs import Defaults, differing_overrides

    d = Defaults()
    ov = ["experiment=toy", "learner=knn", "learner=rf", "seed=0", "seed=3", "scale.n_test=100",
          "scale.n_test=5", "+extra=1", "hydra.verbose=true"]
    assert differing_overrides(ov, d) == ["learner=rf", "seed=3", "scale.n_test=5", "+extra=1"]
